#!/usr/bin/python3
"""KEDA's external scaler, as KEDA's operator calls it: a Python client built from
proto/keda/externalscaler.proto against a real svbrdf-server. The metric is the number of jobs
that want a worker (QUEUED + RUNNING) as the SQLite job store holds them; IsActive is false
when there are none, so that KEDA scales the workers to zero. Only a worker's or an admin's
token may ask.

Usage: keda_scaler_test.py SVBRDF_SERVER_BIN PROTO_DIR
Exit 0 on success, 1 on failure, 77 (ctest: skipped) when python3-grpcio is not installed.
"""
import os
import shutil
import signal
import sys

import svbrdf_py

METRIC = "svbrdf_jobs_wanting_a_worker"


def main():
    if not svbrdf_py.have_grpc():
        return svbrdf_py.SKIP
    import grpc
    server_bin, proto_dir, work, stubs, data_dir = svbrdf_py.setup(sys.argv, "svbrdf_keda_")
    pb, pb_grpc, wpb, wpb_grpc = stubs
    ks, ks_grpc = svbrdf_py.load_keda_stubs(proto_dir, work)
    server = svbrdf_py.Server(server_bin, data_dir)
    try:
        address = server.start()
        channel = grpc.insecure_channel(address)
        api = pb_grpc.ReconstructionStub(channel)
        admin_api = pb_grpc.AdminStub(channel)
        workers = wpb_grpc.WorkerServiceStub(channel)
        scaler = ks_grpc.ExternalScalerStub(channel)
        admin = [("authorization", "Bearer " + server.token("admin"))]
        worker_token = server.token("worker")
        worker = [("authorization", "Bearer " + worker_token)]
        admin_api.CreateUser(pb.CreateUserRequest(name="alice"), metadata=admin)
        alice_token = admin_api.CreateToken(pb.CreateTokenRequest(user="alice"),
                                            metadata=admin).token
        alice = [("authorization", "Bearer " + alice_token)]

        def ref(token=worker_token, **extra):
            metadata = dict(extra)
            if token is not None:
                metadata["token"] = token
            return ks.ScaledObjectRef(name="svbrdf-worker", namespace="svbrdf",
                                      scalerMetadata=metadata)

        def metric(**kwargs):
            reply = scaler.GetMetrics(ks.GetMetricsRequest(scaledObjectRef=ref(**kwargs),
                                                           metricName=METRIC))
            assert len(reply.metricValues) == 1, reply
            value = reply.metricValues[0]
            assert value.metricName == METRIC and value.metricValueFloat == value.metricValue
            return value.metricValue

        def code_of(call):
            try:
                call()
            except grpc.RpcError as e:
                return e.code(), e.details()
            return grpc.StatusCode.OK, ""

        # Who may ask: a worker's token (in the trigger's metadata or the call's header), an
        # admin's; not a user's, not anyone's without a token.
        code, details = code_of(lambda: scaler.IsActive(ref(token=None)))
        assert code == grpc.StatusCode.UNAUTHENTICATED, (code, details)
        code, details = code_of(lambda: scaler.IsActive(ref(token=alice_token)))
        assert code == grpc.StatusCode.PERMISSION_DENIED, (code, details)
        assert code_of(lambda: scaler.IsActive(ref(token=None), metadata=worker))[0] == \
            grpc.StatusCode.OK
        assert code_of(lambda: scaler.IsActive(ref(token=server.token("admin"))))[0] == \
            grpc.StatusCode.OK
        print("ok: no token UNAUTHENTICATED, a user's PERMISSION_DENIED, worker and admin ok")

        # The metric's spec: one job per worker unless the trigger says otherwise.
        spec = scaler.GetMetricSpec(ref()).metricSpecs
        assert len(spec) == 1 and spec[0].metricName == METRIC and spec[0].targetSize == 1, spec
        assert scaler.GetMetricSpec(ref(jobsPerWorker="3")).metricSpecs[0].targetSize == 3
        code, details = code_of(lambda: scaler.GetMetricSpec(ref(jobsPerWorker="two")))
        assert code == grpc.StatusCode.INVALID_ARGUMENT and "jobsPerWorker" in details, details
        code, details = code_of(lambda: scaler.GetMetrics(ks.GetMetricsRequest(
            scaledObjectRef=ref(), metricName="cpu")))
        assert code == grpc.StatusCode.NOT_FOUND and METRIC in details, (code, details)
        print("ok: metric spec (target 1, jobsPerWorker 3; 'two' and an unknown metric refused)")

        # An empty queue: inactive, 0. A job still uploading wants no worker yet.
        assert not scaler.IsActive(ref()).result and metric() == 0
        uploading = api.CreateJob(pb.CreateJobRequest(name="open"), metadata=alice)
        assert not scaler.IsActive(ref()).result and metric() == 0
        stream = scaler.StreamIsActive(ref(), timeout=60)
        assert next(stream).result is False
        print("ok: empty queue: IsActive false, metric 0, StreamIsActive false")

        jobs = []
        for k in range(3):
            job = api.CreateJob(pb.CreateJobRequest(name="job%d" % k), metadata=alice)
            for i in range(2):
                data = os.urandom(50_000 + i)
                api.UploadPhoto(svbrdf_py.photo_chunks(pb, job.job_id, "IMG_%04d.jpg" % i, data),
                                metadata=alice)
            assert api.CommitJob(pb.CommitJobRequest(job_id=job.job_id),
                                 metadata=alice).state == pb.QUEUED
            jobs.append(job.job_id)
            assert metric() == k + 1, (k, metric())
        assert scaler.IsActive(ref()).result
        assert next(stream).result is True
        print("ok: 3 jobs queued: metric 3, IsActive true, the stream said true")

        # A leased job still wants its worker; a finished one does not.
        lease = workers.AcquireLease(wpb.AcquireLeaseRequest(worker_id="w1", wait_ms=5000),
                                     metadata=worker).lease
        assert lease.job_id in jobs and metric() == 3
        workers.FailJob(wpb.FailJobRequest(job_id=lease.job_id, attempt=lease.attempt,
                                           reason="test: not a real capture"), metadata=worker)
        assert metric() == 2, metric()
        for job_id in jobs:
            if job_id != lease.job_id:
                api.CancelJob(pb.CancelJobRequest(job_id=job_id), metadata=alice)
        assert metric() == 0 and not scaler.IsActive(ref()).result
        assert next(stream).result is False
        stream.cancel()
        api.CancelJob(pb.CancelJobRequest(job_id=uploading.job_id), metadata=alice)
        print("ok: leased 3, failed 2, cancelled 0: IsActive false, the stream said false")
        print("PASS")
        return 0
    finally:
        server.stop(signal.SIGTERM)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
