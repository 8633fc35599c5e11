#!/usr/bin/python3
"""Fault test: svbrdf-server's data directory on a small tmpfs that fills up.
  - an upload that meets the full disk gets RESOURCE_EXHAUSTED saying the disk is full;
  - the server stays up, and nothing accepted before is lost (photos complete, blobs intact);
  - when space returns, the broken upload resumes from QueryUpload's offset and the job commits;
  - PRAGMA integrity_check of jobs.db is "ok" at the end.

Usage: disk_full_test.py SVBRDF_SERVER_BIN PROTO_DIR
Exit 0 on success, 1 on failure, 77 (ctest: skipped) without python3-grpcio or without the
right to mount a tmpfs (not root).
"""
import hashlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys

import svbrdf_py

PHOTO = 1 << 20


def upload(api, pb, user, job_id, name, data, offset=0):
    return api.UploadPhoto(svbrdf_py.photo_chunks(pb, job_id, name, data, offset, 256 << 10),
                           metadata=user, timeout=30)


def main():
    if not svbrdf_py.have_grpc():
        return svbrdf_py.SKIP
    import grpc
    server_bin, _, work, stubs, data_dir = svbrdf_py.setup(sys.argv, "svbrdf_full_")
    pb, pb_grpc, _, _ = stubs
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", data_dir],
                      stderr=subprocess.DEVNULL).returncode != 0:
        print("cannot mount a tmpfs here (needs root); skipping")
        shutil.rmtree(work, ignore_errors=True)
        return svbrdf_py.SKIP
    server = svbrdf_py.Server(server_bin, data_dir)
    try:
        address = server.start()
        channel = grpc.insecure_channel(address)
        api = pb_grpc.ReconstructionStub(channel)
        user = [("authorization", "Bearer " + server.token("admin"))]

        kept = pb.CreateJobRequest(name="kept")
        kept = api.CreateJob(kept, metadata=user)
        accepted = {"IMG_%04d.jpg" % i: os.urandom(PHOTO) for i in range(3)}
        for name, data in accepted.items():
            assert upload(api, pb, user, kept.job_id, name, data).photo.complete
        # Leave about 1.5 MiB: the next photos cannot all fit.
        filler = os.path.join(data_dir, "filler")
        stats = os.statvfs(data_dir)
        with open(filler, "wb") as f:
            f.write(b"\0" * max(0, stats.f_bavail * stats.f_frsize - (3 << 19)))

        job = api.CreateJob(pb.CreateJobRequest(name="too-big"), metadata=user)
        photos = [os.urandom(PHOTO) for _ in range(4)]
        failed = None
        for i, data in enumerate(photos):
            try:
                upload(api, pb, user, job.job_id, "NEW_%04d.jpg" % i, data)
            except grpc.RpcError as e:
                failed = (i, e)
                break
        assert failed is not None, "every upload fit on a full disk"
        index, error = failed
        assert error.code() == grpc.StatusCode.RESOURCE_EXHAUSTED, (error.code(), error.details())
        assert "disk" in error.details(), error.details()
        print("upload %d on the full disk: %s: %s" % (index, error.code().name, error.details()))

        # The server is up and what it accepted before is whole.
        info = api.ServerInfo(pb.ServerInfoRequest(), metadata=user)
        assert info.user == "admin"
        got = api.GetJob(pb.GetJobRequest(job_id=kept.job_id, include_photos=True), metadata=user)
        assert sorted(p.name for p in got.photos if p.complete) == sorted(accepted), got.photos
        for name, data in accepted.items():
            sha = hashlib.sha256(data).hexdigest()
            assert open(os.path.join(data_dir, "blobs", "sha256", sha[:2], sha), "rb").read() \
                == data, name

        # Space returns: the broken upload resumes where the server says, the rest go in.
        os.remove(filler)
        name = "NEW_%04d.jpg" % index
        offset = api.QueryUpload(pb.QueryUploadRequest(job_id=job.job_id, name=name),
                                 metadata=user).photo.committed_bytes
        assert 0 <= offset < PHOTO, offset
        assert upload(api, pb, user, job.job_id, name, photos[index], offset).photo.complete
        for i in range(index + 1, len(photos)):
            assert upload(api, pb, user, job.job_id, "NEW_%04d.jpg" % i, photos[i]).photo.complete
        committed = api.CommitJob(pb.CommitJobRequest(job_id=job.job_id), metadata=user)
        assert committed.state == pb.QUEUED, committed
        server.stop(signal.SIGTERM)
        db = sqlite3.connect(os.path.join(data_dir, "jobs.db"))
        integrity = db.execute("PRAGMA integrity_check").fetchone()[0]
        db.close()
        assert integrity == "ok", integrity
        print("disk full: RESOURCE_EXHAUSTED at photo %d, nothing lost, resumed at byte %d after "
              "space returned, integrity ok" % (index, offset))
        return 0
    except AssertionError as e:
        print("FAIL: %s" % e)
        return 1
    finally:
        server.stop(signal.SIGKILL)
        subprocess.run(["umount", data_dir], stderr=subprocess.DEVNULL)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
