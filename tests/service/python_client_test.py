#!/usr/bin/python3
"""Interop test: a Python client built only from proto/svbrdf/v1/*.proto (Debian's
python3-grpcio + python3-protobuf, stubs from protoc + grpc_python_plugin) runs create, upload,
commit, watch and download against a real svbrdf-server, with a Python fake worker.

Usage: python_client_test.py SVBRDF_SERVER_BIN PROTO_DIR
Exit 0 on success, 1 on failure, 77 (ctest: skipped) when python3-grpcio is not installed.
"""
import os
import shutil
import signal
import sys
import threading

import svbrdf_py


def main():
    if not svbrdf_py.have_grpc():
        return svbrdf_py.SKIP
    import grpc
    server_bin, _, work, stubs, data_dir = svbrdf_py.setup(sys.argv, "svbrdf_py_")
    pb, pb_grpc, wpb, wpb_grpc = stubs
    server = svbrdf_py.Server(server_bin, data_dir)
    try:
        address = server.start()
        channel = grpc.insecure_channel(address)
        api = pb_grpc.ReconstructionStub(channel)
        workers = wpb_grpc.WorkerServiceStub(channel)
        user = [("authorization", "Bearer " + server.token("admin"))]
        worker = [("authorization", "Bearer " + server.token("worker"))]

        job = api.CreateJob(pb.CreateJobRequest(name="py"), metadata=user)
        assert job.state == pb.UPLOADING, job
        photos = {"IMG_%04d.jpg" % i: os.urandom(200_000 + i) for i in range(2)}
        for name, data in photos.items():
            reply = api.UploadPhoto(svbrdf_py.photo_chunks(pb, job.job_id, name, data),
                                    metadata=user)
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

            workers.UploadArtifact(svbrdf_py.artifact_chunks(
                pb, wpb, lease, "model.glb", "model/gltf-binary", result), metadata=worker)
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
        server.stop(signal.SIGTERM)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
