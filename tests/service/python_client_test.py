#!/usr/bin/python3
"""Interop test: a Python client built only from proto/svbrdf/v1/*.proto (Debian's
python3-grpcio + python3-protobuf, stubs from protoc + grpc_python_plugin) runs create, upload,
commit, watch and download against a real svbrdf-server, with a Python fake worker.

Usage: python_client_test.py SVBRDF_SERVER_BIN PROTO_DIR
Exit 0 on success, 1 on failure, 77 (ctest: skipped) when python3-grpcio is not installed.
"""
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time


def main():
    try:
        import grpc  # noqa: F401
    except ImportError:
        print("python3-grpcio is not installed (apt-get install python3-grpcio); skipping")
        return 77
    server_bin, proto_dir = sys.argv[1], sys.argv[2]
    work = tempfile.mkdtemp(prefix="svbrdf_py_")
    gen = os.path.join(work, "gen")
    os.makedirs(gen)
    subprocess.run(["protoc", "--proto_path=" + proto_dir, "--python_out=" + gen,
                    "--grpc_out=" + gen, "--plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin",
                    "svbrdf/v1/reconstruction.proto", "svbrdf/v1/worker.proto"], check=True)
    for d in ("svbrdf", "svbrdf/v1"):
        open(os.path.join(gen, d, "__init__.py"), "a").close()
    sys.path.insert(0, gen)
    import grpc
    from svbrdf.v1 import reconstruction_pb2 as pb
    from svbrdf.v1 import reconstruction_pb2_grpc as pb_grpc
    from svbrdf.v1 import worker_pb2 as wpb
    from svbrdf.v1 import worker_pb2_grpc as wpb_grpc

    data_dir = os.path.join(work, "data")
    os.makedirs(data_dir)
    port_file = os.path.join(data_dir, "port")
    server = subprocess.Popen([server_bin, "--data-dir", data_dir, "--grpc-listen", "127.0.0.1:0",
                               "--port-file", port_file, "--local-workers", "0",
                               "--log-level", "warn"])
    try:
        for _ in range(200):
            if os.path.exists(port_file):
                break
            time.sleep(0.025)
        address = "127.0.0.1:" + open(port_file).read().strip()
        admin_token = open(os.path.join(data_dir, "admin.token")).read().strip()
        worker_token = open(os.path.join(data_dir, "worker.token")).read().strip()
        channel = grpc.insecure_channel(address)
        api = pb_grpc.ReconstructionStub(channel)
        workers = wpb_grpc.WorkerServiceStub(channel)
        user = [("authorization", "Bearer " + admin_token)]
        worker = [("authorization", "Bearer " + worker_token)]

        job = api.CreateJob(pb.CreateJobRequest(name="py"), metadata=user)
        assert job.state == pb.UPLOADING, job
        photos = {"IMG_%04d.jpg" % i: os.urandom(200_000 + i) for i in range(2)}
        for name, data in photos.items():
            def chunks(name=name, data=data):
                yield pb.UploadPhotoRequest(header=pb.PhotoHeader(
                    job_id=job.job_id, name=name, size_bytes=len(data),
                    sha256=hashlib.sha256(data).hexdigest()))
                for pos in range(0, len(data), 65536):
                    yield pb.UploadPhotoRequest(chunk=data[pos:pos + 65536])
            reply = api.UploadPhoto(chunks(), metadata=user)
            assert reply.photo.complete, reply
        committed = api.CommitJob(pb.CommitJobRequest(job_id=job.job_id), metadata=user)
        assert committed.state == pb.QUEUED, committed

        result = os.urandom(1_500_000)

        def fake_worker():
            lease = workers.AcquireLease(wpb.AcquireLeaseRequest(worker_id="py", wait_ms=5000),
                                         metadata=worker).lease
            for photo in lease.photos:
                got = b"".join(m.data for m in workers.FetchPhoto(wpb.FetchPhotoRequest(
                    job_id=lease.job_id, attempt=lease.attempt, name=photo.name),
                    metadata=worker))
                assert got == photos[photo.name]
            workers.Heartbeat(wpb.HeartbeatRequest(
                job_id=lease.job_id, attempt=lease.attempt,
                progress=pb.Progress(stage="sfm", fraction=0.5)), metadata=worker)

            def artifact():
                yield wpb.UploadArtifactRequest(header=wpb.ArtifactHeader(
                    job_id=lease.job_id, attempt=lease.attempt, artifact=pb.Artifact(
                        name="model.glb", media_type="model/gltf-binary",
                        size_bytes=len(result), sha256=hashlib.sha256(result).hexdigest())))
                for pos in range(0, len(result), 1 << 20):
                    yield wpb.UploadArtifactRequest(chunk=result[pos:pos + (1 << 20)])
            workers.UploadArtifact(artifact(), metadata=worker)
            workers.CompleteJob(wpb.CompleteJobRequest(job_id=lease.job_id,
                                                       attempt=lease.attempt), metadata=worker)

        thread = threading.Thread(target=fake_worker)
        thread.start()
        seqs, final = [], None
        for event in api.WatchJob(pb.WatchJobRequest(job_id=job.job_id, until_terminal=True),
                                  metadata=user, timeout=60):
            seqs.append(event.seq)
            if event.HasField("state_change"):
                final = event.state_change.to
        thread.join()
        assert final == pb.SUCCEEDED, final
        assert seqs == list(range(1, len(seqs) + 1)), seqs
        got = b"".join(m.data for m in api.DownloadArtifact(
            pb.DownloadArtifactRequest(job_id=job.job_id, name="model.glb"), metadata=user))
        assert got == result
        print("python client: create, upload, commit, watch (%d events), download OK" % len(seqs))
        return 0
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=30)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
