"""Shared by the Python service tests: stubs generated from proto/ with Debian's protoc and
grpc_python_plugin, and a real svbrdf-server process on a free loopback port."""
import os
import subprocess
import sys
import time

SKIP = 77  # ctest's SKIP_RETURN_CODE for these tests


def have_grpc():
    try:
        import grpc  # noqa: F401
        return True
    except ImportError:
        print("python3-grpcio is not installed (apt-get install python3-grpcio); skipping")
        return False


def load_stubs(proto_dir, work):
    """Generates the svbrdf.v1 stubs into WORK/gen and returns (pb, pb_grpc, wpb, wpb_grpc)."""
    gen = os.path.join(work, "gen")
    os.makedirs(gen, exist_ok=True)
    subprocess.run(["protoc", "--proto_path=" + proto_dir, "--python_out=" + gen,
                    "--grpc_out=" + gen, "--plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin",
                    "svbrdf/v1/reconstruction.proto", "svbrdf/v1/worker.proto"], check=True)
    for d in ("svbrdf", "svbrdf/v1"):
        open(os.path.join(gen, d, "__init__.py"), "a").close()
    sys.path.insert(0, gen)
    from svbrdf.v1 import reconstruction_pb2 as pb
    from svbrdf.v1 import reconstruction_pb2_grpc as pb_grpc
    from svbrdf.v1 import worker_pb2 as wpb
    from svbrdf.v1 import worker_pb2_grpc as wpb_grpc
    return pb, pb_grpc, wpb, wpb_grpc


def load_keda_stubs(proto_dir, work):
    """Generates KEDA's external scaler stubs into WORK/gen and returns (ks, ks_grpc)."""
    gen = os.path.join(work, "gen")
    os.makedirs(gen, exist_ok=True)
    subprocess.run(["protoc", "--proto_path=" + proto_dir, "--python_out=" + gen,
                    "--grpc_out=" + gen, "--plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin",
                    "keda/externalscaler.proto"], check=True)
    open(os.path.join(gen, "keda", "__init__.py"), "a").close()
    sys.path.insert(0, gen)
    from keda import externalscaler_pb2 as ks
    from keda import externalscaler_pb2_grpc as ks_grpc
    return ks, ks_grpc


def setup(argv, prefix):
    """The common start of a test: (server_bin, proto_dir, work dir, stubs, data dir) from
    argv = [script, SVBRDF_SERVER_BIN, PROTO_DIR, ...]; stubs as load_stubs returns them."""
    import tempfile
    server_bin, proto_dir = argv[1], argv[2]
    work = tempfile.mkdtemp(prefix=prefix)
    stubs = load_stubs(proto_dir, work)
    data_dir = os.path.join(work, "data")
    os.makedirs(data_dir)
    return server_bin, proto_dir, work, stubs, data_dir


class Server:
    """svbrdf-server on DATA_DIR with no local workers; start() waits for its port file."""

    def __init__(self, server_bin, data_dir, *flags):
        self.server_bin, self.data_dir, self.flags = server_bin, data_dir, list(flags)
        self.process = None
        self.address = None

    def start(self, log=None):
        port_file = os.path.join(self.data_dir, "port")
        if os.path.exists(port_file):
            os.remove(port_file)
        self.process = subprocess.Popen(
            [self.server_bin, "--data-dir", self.data_dir, "--grpc-listen", "127.0.0.1:0",
             "--http-listen", "127.0.0.1:0",
             "--port-file", port_file, "--local-workers", "0", "--log-level", "warn"] + self.flags,
            stderr=log)
        for _ in range(400):
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            if self.process.poll() is not None:
                raise RuntimeError("svbrdf-server exited with %d" % self.process.returncode)
            time.sleep(0.025)
        self.address = "127.0.0.1:" + open(port_file).read().strip()
        return self.address

    def token(self, name):
        return open(os.path.join(self.data_dir, name + ".token")).read().strip()

    def stop(self, sig):
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(sig)
            self.process.wait(timeout=30)
        self.process = None


def photo_chunks(pb, job_id, name, data, offset=0, chunk=65536):
    """An UploadPhoto request stream: the header, then DATA[offset:] in chunks."""
    import hashlib
    yield pb.UploadPhotoRequest(header=pb.PhotoHeader(
        job_id=job_id, name=name, size_bytes=len(data),
        sha256=hashlib.sha256(data).hexdigest(), write_offset=offset))
    for pos in range(offset, len(data), chunk):
        yield pb.UploadPhotoRequest(chunk=data[pos:pos + chunk])


def artifact_chunks(pb, wpb, lease, name, media_type, data):
    """An UploadArtifact request stream for LEASE: the header, then DATA in 1 MiB chunks."""
    import hashlib
    yield wpb.UploadArtifactRequest(header=wpb.ArtifactHeader(
        job_id=lease.job_id, attempt=lease.attempt, artifact=pb.Artifact(
            name=name, media_type=media_type, size_bytes=len(data),
            sha256=hashlib.sha256(data).hexdigest())))
    for pos in range(0, len(data), 1 << 20):
        yield wpb.UploadArtifactRequest(chunk=data[pos:pos + (1 << 20)])
