#!/usr/bin/python3
"""Fault test: svbrdf-server is killed with SIGKILL at random moments (seeded) while a client
creates jobs, uploads photos and commits them and a worker leases, fetches, uploads a result and
completes. After every restart:
  - PRAGMA integrity_check of jobs.db is "ok";
  - every job whose CreateJob was answered exists, once (names are unique per call; ids unique);
  - every answered CommitJob left its job past UPLOADING, every answered CompleteJob SUCCEEDED;
  - every complete photo and every artifact has its blob, with the right size and sha256.
After the last round the garbage collection (which runs at start) leaves no blob that nothing
refers to and no partial upload of a job past UPLOADING.

Usage: crash_test.py SVBRDF_SERVER_BIN PROTO_DIR [ROUNDS] [SEED]
Exit 0 on success, 1 on failure, 77 (ctest: skipped) when python3-grpcio is not installed.
"""
import hashlib
import os
import random
import shutil
import signal
import sqlite3
import sys
import threading
import time

import svbrdf_py


class Ledger:
    """What the server acknowledged, as the clients saw it."""

    def __init__(self):
        self.lock = threading.Lock()
        self.created = {}  # job name -> job id
        self.committed = set()
        self.completed = set()
        self.calls = 0

    def note(self, kind, value, job_id=None):
        with self.lock:
            self.calls += 1
            if kind == "created":
                self.created[value] = job_id
            elif kind == "committed":
                self.committed.add(value)
            else:
                self.completed.add(value)


def client_loop(api, pb, user, rng, ledger, round_index, stop, photo_pool):
    import grpc
    k = 0
    try:
        while not stop.is_set():
            name = "r%d-j%d" % (round_index, k)
            k += 1
            job = api.CreateJob(pb.CreateJobRequest(name=name), metadata=user, timeout=10)
            ledger.note("created", name, job.job_id)
            for i in range(rng.randint(1, 3)):
                # Now and then the same bytes as an earlier photo: deduplicated within the user.
                data = rng.choice(photo_pool) if photo_pool and rng.random() < 0.3 else \
                    rng.randbytes(rng.randint(70_000, 400_000))
                photo_pool.append(data)

                api.UploadPhoto(svbrdf_py.photo_chunks(pb, job.job_id, "IMG_%04d.jpg" % i, data),
                                metadata=user, timeout=10)
            api.CommitJob(pb.CommitJobRequest(job_id=job.job_id), metadata=user, timeout=10)
            ledger.note("committed", job.job_id)
    except grpc.RpcError:
        pass  # the server died


def worker_loop(workers, wpb, pb, worker, rng, ledger, stop):
    import grpc
    try:
        while not stop.is_set():
            lease = workers.AcquireLease(wpb.AcquireLeaseRequest(worker_id="crash", wait_ms=200),
                                         metadata=worker, timeout=10)
            if not lease.HasField("lease"):
                continue
            lease = lease.lease
            for photo in lease.photos:
                got = b"".join(m.data for m in workers.FetchPhoto(wpb.FetchPhotoRequest(
                    job_id=lease.job_id, attempt=lease.attempt, name=photo.name),
                    metadata=worker, timeout=10))
                if hashlib.sha256(got).hexdigest() != photo.sha256:
                    raise AssertionError("job %s: photo %s came back with other bytes"
                                         % (lease.job_id, photo.name))
            result = rng.randbytes(rng.randint(10_000, 300_000))

            workers.UploadArtifact(svbrdf_py.artifact_chunks(
                pb, wpb, lease, "model.glb", "model/gltf-binary", result),
                metadata=worker, timeout=10)
            workers.CompleteJob(wpb.CompleteJobRequest(job_id=lease.job_id,
                                                       attempt=lease.attempt),
                                metadata=worker, timeout=10)
            ledger.note("completed", lease.job_id)
    except grpc.RpcError:
        pass


def blob_path(data_dir, sha):
    return os.path.join(data_dir, "blobs", "sha256", sha[:2], sha)


def check_blob(data_dir, sha, size, what):
    path = blob_path(data_dir, sha)
    if not os.path.exists(path):
        raise AssertionError("%s: blob %s is missing" % (what, sha))
    data = open(path, "rb").read()
    if len(data) != size or hashlib.sha256(data).hexdigest() != sha:
        raise AssertionError("%s: blob %s has other bytes (%d of %d)" % (what, sha, len(data), size))


def check_store(data_dir, ledger):
    db = sqlite3.connect("file:%s?mode=ro" % os.path.join(data_dir, "jobs.db"), uri=True)
    try:
        integrity = db.execute("PRAGMA integrity_check").fetchone()[0]
        if integrity != "ok":
            raise AssertionError("integrity_check: " + integrity)
        jobs = db.execute("SELECT id, name, state FROM jobs").fetchall()
        ids = [row[0] for row in jobs]
        if len(ids) != len(set(ids)):
            raise AssertionError("duplicate job ids")
        by_name = {}
        for job_id, name, state in jobs:
            if name in by_name:
                raise AssertionError("job %s stored twice" % name)
            by_name[name] = (str(job_id), state)
        for name, job_id in ledger.created.items():
            if by_name.get(name, (None,))[0] != job_id:
                raise AssertionError("acknowledged job %s (id %s) lost" % (name, job_id))
        states = {job_id: state for job_id, state in by_name.values()}
        for job_id in ledger.committed:
            if states[job_id] == "UPLOADING":
                raise AssertionError("committed job %s is UPLOADING again" % job_id)
        for job_id in ledger.completed:
            if states[job_id] != "SUCCEEDED":
                raise AssertionError("completed job %s is %s" % (job_id, states[job_id]))
        for job_id, name, sha, size in db.execute(
                "SELECT job_id, name, sha256, size_bytes FROM photos "
                "WHERE committed_bytes = size_bytes"):
            check_blob(data_dir, sha, size, "job %s photo %s" % (job_id, name))
        for job_id, name, sha, size in db.execute(
                "SELECT job_id, name, sha256, size_bytes FROM artifacts"):
            check_blob(data_dir, sha, size, "job %s artifact %s" % (job_id, name))
        referenced = {row[0] for row in db.execute(
            "SELECT sha256 FROM photos UNION SELECT sha256 FROM artifacts")}
        live = {(state, str(job_id)) for job_id, state in db.execute(
            "SELECT id, state FROM jobs WHERE state IN ('UPLOADING', 'RUNNING')")}
        return len(jobs), referenced, live
    finally:
        db.close()


def leftovers(data_dir, referenced, live):
    """Blobs nothing refers to, partial photo uploads of jobs past UPLOADING and partial artifact
    uploads of jobs no longer RUNNING."""
    blobs = []
    for root, _, files in os.walk(os.path.join(data_dir, "blobs", "sha256")):
        blobs += [f for f in files if f not in referenced]
    uploads = []
    for f in os.listdir(os.path.join(data_dir, "blobs", "uploads")):
        wanted = {"j": "UPLOADING", "a": "RUNNING"}.get(f[:1])
        if wanted and (wanted, f[1:].split("-")[0]) not in live:
            uploads.append(f)
    return blobs, uploads


def main():
    if not svbrdf_py.have_grpc():
        return svbrdf_py.SKIP
    import grpc
    server_bin, _, work, stubs, data_dir = svbrdf_py.setup(sys.argv, "svbrdf_crash_")
    pb, pb_grpc, wpb, wpb_grpc = stubs
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 50
    seed = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    rng = random.Random(seed)
    log = open(os.path.join(work, "server.log"), "ab")
    server = svbrdf_py.Server(server_bin, data_dir, "--lease-seconds", "2", "--retry-cap", "100")
    ledger = Ledger()
    photo_pool = []
    started = time.time()
    try:
        for round_index in range(rounds):
            address = server.start(log)
            channel = grpc.insecure_channel(address)
            api = pb_grpc.ReconstructionStub(channel)
            workers = wpb_grpc.WorkerServiceStub(channel)
            user = [("authorization", "Bearer " + server.token("admin"))]
            worker = [("authorization", "Bearer " + server.token("worker"))]
            stop = threading.Event()
            threads = [
                threading.Thread(target=client_loop, args=(
                    api, pb, user, random.Random(rng.random()), ledger, round_index, stop,
                    photo_pool)),
                threading.Thread(target=worker_loop, args=(
                    workers, wpb, pb, worker, random.Random(rng.random()), ledger, stop)),
            ]
            for t in threads:
                t.start()
            time.sleep(rng.uniform(0.05, 1.5))
            server.stop(signal.SIGKILL)
            stop.set()
            for t in threads:
                t.join(timeout=30)
            channel.close()
            check_store(data_dir, ledger)
        # The last start collects what the kills left behind. Which jobs were live is read
        # before it: a lease that expires after the collection leaves its partial artifact to
        # the next one.
        _, _, live = check_store(data_dir, ledger)
        server.start(log)
        deadline = time.time() + 10
        while True:
            count, referenced, _ = check_store(data_dir, ledger)
            blobs, uploads = leftovers(data_dir, referenced, live)
            if not blobs and not uploads:
                break
            if time.time() > deadline:
                raise AssertionError("garbage left after restart: %d blobs, %d uploads (%s)"
                                     % (len(blobs), len(uploads), (blobs + uploads)[:3]))
            time.sleep(0.2)
        server.stop(signal.SIGTERM)
        print("crash test: %d SIGKILLs (seed %d) in %.0f s; %d jobs (%d committed, %d completed "
              "acknowledged), %d acknowledged calls; integrity ok, nothing lost or duplicated, "
              "no garbage left" % (rounds, seed, time.time() - started, count,
                                   len(ledger.committed), len(ledger.completed), ledger.calls))
        return 0
    except AssertionError as e:
        print("FAIL: %s (work dir %s kept)" % (e, work))
        work = None
        return 1
    finally:
        server.stop(signal.SIGKILL)
        log.close()
        if work:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
