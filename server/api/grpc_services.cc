// The thin gRPC layer (STYLE.md "Thin service layer"): each RPC authenticates, validates and
// converts the request, calls ServiceCore, converts the result and maps the status with
// ToGrpcStatus. No business logic here.
#include "server/api/grpc_services.h"

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"
#include "server/api/convert.h"
#include "server/api/grpc_status.h"
#include "svbrdf/v1/reconstruction.grpc.pb.h"
#include "svbrdf/v1/worker.grpc.pb.h"

#ifndef SVBRDF_VERSION
#define SVBRDF_VERSION "0.0.0"
#endif

namespace svbrdf::server {
namespace {

constexpr int64_t kMaxDownloadChunk = 1 << 20;

// The caller of an RPC from its `authorization` metadata.
absl::StatusOr<User> Caller(ServiceCore& core, const grpc::ServerContextBase* context) {
  const auto& metadata = context->client_metadata();
  auto it = metadata.find("authorization");
  std::string value;
  if (it != metadata.end()) value.assign(it->second.data(), it->second.size());
  return core.Authenticate(value);
}

// Runs a handler body that returns absl::Status and maps the result: the one exit of every RPC.
// Exceptions (from a library, never ours) do not cross into gRPC: they become INTERNAL.
template <typename Body>
grpc::Status Handle(Body&& body) {
  try {
    return ToGrpcStatus(body());
  } catch (const std::exception& e) {
    return ToGrpcStatus(absl::InternalError(absl::StrCat("unexpected exception: ", e.what())));
  }
}

// WatchJob on gRPC's callback API: a stream holds no thread while it waits. It writes the
// events after `after_seq` in batches; when it has caught up it subscribes to the job's next
// write (ServiceCore::SubscribeEvents) and goes on from the notifier's wake. It ends at the
// terminal state (until_terminal), on the client's cancel, or with UNAVAILABLE when the server
// stops. Lifetime: owned by itself from Start until OnDone; a wake that comes later finds it
// gone through the weak pointer.
class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent>,
                           public std::enable_shared_from_this<WatchReactor> {
 public:
  static WatchReactor* Start(ServiceCore& core, grpc::CallbackServerContext* context,
                             const v1::WatchJobRequest& request) {
    auto reactor = std::shared_ptr<WatchReactor>(new WatchReactor(core, request));
    reactor->self_ = reactor;
    absl::Status started = reactor->Begin(context);
    if (started.ok()) {
      reactor->Pump();
    } else {
      reactor->FinishOnce(ToGrpcStatus(started));
    }
    return reactor.get();
  }

  void OnWriteDone(bool ok) override {
    {
      std::lock_guard lock(mutex_);
      writing_ = false;
      if (ok) {
        after_ = pending_.front().seq();
        pending_.pop_front();
      }
    }
    if (!ok) return FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    Pump();
  }

  void OnCancel() override {
    FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "watch cancelled by the client"));
  }

  void OnDone() override {
    uint64_t subscription = 0;
    {
      std::lock_guard lock(mutex_);
      subscription = subscription_;
      subscription_ = 0;
    }
    if (subscription != 0) core_.Unsubscribe(subscription);
    self_.reset();  // the last owner: deleted here unless a wake holds it for a moment
  }

 private:
  static constexpr int kBatch = 200;

  WatchReactor(ServiceCore& core, const v1::WatchJobRequest& request)
      : core_(core),
        until_terminal_(request.until_terminal()),
        after_(std::max<int64_t>(0, request.after_seq())),
        job_text_(request.job_id()) {}

  absl::Status Begin(grpc::CallbackServerContext* context) {
    SVBRDF_ASSIGN_OR_RETURN(caller_, Caller(core_, context));
    SVBRDF_ASSIGN_OR_RETURN(job_id_, ParseId(job_text_, "job_id"));
    return core_.GetJob(caller_, job_id_).status();  // ownership, once
  }

  // Writes the next event, or reads the next batch, or waits for the job's next write, or ends.
  // Decides under mutex_; calls into gRPC (StartWrite, Finish) outside it, since a reaction may
  // run at once on this thread.
  void Pump() {
    std::optional<grpc::Status> finish;
    const v1::JobEvent* write = nullptr;
    {
      std::lock_guard lock(mutex_);
      if (finished_ || writing_) return;
      finish = NextStepLocked(&write);
      if (write != nullptr) writing_ = true;
      if (finish) finished_ = true;
    }
    if (write != nullptr) StartWrite(write);
    if (finish) Finish(*finish);
  }

  // The status to end with, or the event to write next (`*write`), or neither (subscribed).
  std::optional<grpc::Status> NextStepLocked(const v1::JobEvent** write) {
    if (pending_.empty()) {
      absl::StatusOr<std::vector<Event>> events =
          core_.ListEvents(caller_, job_id_, after_, kBatch);
      if (!events.ok()) return ToGrpcStatus(events.status());
      for (const Event& event : *events) pending_.push_back(ToProto(event));
    }
    if (!pending_.empty()) {
      *write = &pending_.front();  // stays put until OnWriteDone pops it
      return std::nullopt;
    }
    if (until_terminal_) {
      absl::StatusOr<bool> finished = core_.EventsFinished(caller_, job_id_, after_);
      if (!finished.ok()) return ToGrpcStatus(finished.status());
      if (*finished) return grpc::Status::OK;
    }
    if (core_.stopping()) {
      return grpc::Status(
          grpc::StatusCode::UNAVAILABLE,
          absl::StrCat("server shutting down; reconnect and watch with after_seq=", after_));
    }
    std::weak_ptr<WatchReactor> weak = self_;
    subscription_ = core_.SubscribeEvents(job_id_, after_, [weak] {
      if (auto reactor = weak.lock()) reactor->Woken();
    });
    return std::nullopt;
  }

  void Woken() {
    {
      std::lock_guard lock(mutex_);
      subscription_ = 0;
    }
    Pump();
  }

  void FinishOnce(const grpc::Status& status) {
    {
      std::lock_guard lock(mutex_);
      if (finished_) return;
      finished_ = true;
    }
    Finish(status);
  }

  ServiceCore& core_;
  const bool until_terminal_;
  std::shared_ptr<WatchReactor> self_;
  std::mutex mutex_;
  User caller_;
  int64_t job_id_ = 0;
  int64_t after_;  // the last seq written (or asked for)
  std::string job_text_;
  std::deque<v1::JobEvent> pending_;  // read, not yet written; front() is being written
  bool writing_ = false;
  bool finished_ = false;
  uint64_t subscription_ = 0;
};

// Cancels upload streams that stay silent too long (a client that stopped sending but keeps the
// connection would otherwise hold a server thread for good). One thread checks every stream it
// watches a few times per timeout.
class StallWatch {
 public:
  explicit StallWatch(int64_t idle_ms) : idle_(idle_ms), thread_([this] { Loop(); }) {}
  ~StallWatch() {
    {
      std::lock_guard lock(mutex_);
      exit_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

  // Watches `context` until the returned guard goes; Touch() after each message.
  class Watched {
   public:
    Watched(StallWatch& watch, grpc::ServerContext* context) : watch_(watch) {
      std::lock_guard lock(watch_.mutex_);
      id_ = watch_.next_id_++;
      watch_.streams_[id_] = {context, Clock::now(), false};
    }
    ~Watched() {
      std::lock_guard lock(watch_.mutex_);
      watch_.streams_.erase(id_);
    }
    void Touch() {
      std::lock_guard lock(watch_.mutex_);
      watch_.streams_[id_].last = Clock::now();
    }
    // True when the watch cancelled the stream for its silence.
    bool TimedOut() {
      std::lock_guard lock(watch_.mutex_);
      return watch_.streams_[id_].timed_out;
    }

   private:
    StallWatch& watch_;
    uint64_t id_ = 0;
  };

  int64_t idle_ms() const { return idle_.count(); }

 private:
  using Clock = std::chrono::steady_clock;
  struct Stream {
    grpc::ServerContext* context = nullptr;
    Clock::time_point last;
    bool timed_out = false;
  };

  void Loop() {
    std::unique_lock lock(mutex_);
    while (!exit_) {
      cv_.wait_for(lock,
                   std::max<std::chrono::milliseconds>(idle_ / 4, std::chrono::milliseconds(25)));
      const auto now = Clock::now();
      for (auto& [id, stream] : streams_) {
        if (!stream.timed_out && now - stream.last > idle_) {
          stream.timed_out = true;
          stream.context->TryCancel();
        }
      }
    }
  }

  const std::chrono::milliseconds idle_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool exit_ = false;
  uint64_t next_id_ = 1;
  std::map<uint64_t, Stream> streams_;
  std::thread thread_;
};

absl::Status StalledError(const StallWatch& watch) {
  return absl::DeadlineExceededError(
      absl::StrCat("the upload sent nothing for ", watch.idle_ms(),
                   " ms and was stopped; what arrived is kept: resume from QueryUpload's offset"));
}

class ReconstructionService final
    : public v1::Reconstruction::WithCallbackMethod_WatchJob<v1::Reconstruction::Service> {
 public:
  ReconstructionService(ServiceCore* core, std::shared_ptr<StallWatch> stall_watch)
      : core_(*core), stall_watch_(std::move(stall_watch)) {}

  grpc::Status CreateJob(grpc::ServerContext* context, const v1::CreateJobRequest* request,
                         v1::Job* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(
          Job job, core_.CreateJob(caller, request->name(), FromProto(request->options()),
                                   request->priority(), request->request_id()));
      *response = ToProto(job, caller.name);
      return absl::OkStatus();
    });
  }

  grpc::Status UploadPhoto(grpc::ServerContext* context,
                           grpc::ServerReader<v1::UploadPhotoRequest>* reader,
                           v1::UploadPhotoResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      v1::UploadPhotoRequest message;
      if (!reader->Read(&message) || !message.has_header()) {
        return absl::InvalidArgumentError(
            "the first UploadPhoto message must be the header (job_id, name, size_bytes, sha256)");
      }
      const v1::PhotoHeader header = message.header();  // a copy: `message` is reused
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(header.job_id(), "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(
          PhotoUpload upload,
          core_.BeginPhotoUpload(caller, job_id, header.name(), header.size_bytes(),
                                 header.sha256(), header.write_offset()));
      if (!upload.deduplicated) {
        StallWatch::Watched watched(*stall_watch_, context);
        while (reader->Read(&message)) {
          watched.Touch();
          if (!message.has_chunk()) {
            return absl::InvalidArgumentError("only chunks may follow the header");
          }
          SVBRDF_RETURN_IF_ERROR(core_.CheckChunk(upload, message.chunk().size()));
          SVBRDF_RETURN_IF_ERROR(common::Annotate(upload.writer->Append(message.chunk()),
                                                  absl::StrCat("photo ", header.name())));
        }
        if (watched.TimedOut()) return StalledError(*stall_watch_);
        if (context->IsCancelled()) {
          return absl::CancelledError("upload cancelled; resume from QueryUpload's offset");
        }
        if (upload.writer->committed_bytes() == header.size_bytes()) {
          SVBRDF_ASSIGN_OR_RETURN(upload.photo, core_.FinishPhotoUpload(upload));
        } else {
          upload.photo.committed_bytes = upload.writer->committed_bytes();
        }
      }
      *response->mutable_photo() = ToProto(upload.photo);
      response->set_deduplicated(upload.deduplicated);
      return absl::OkStatus();
    });
  }

  grpc::Status QueryUpload(grpc::ServerContext* context, const v1::QueryUploadRequest* request,
                           v1::QueryUploadResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(Photo photo, core_.QueryUpload(caller, job_id, request->name()));
      *response->mutable_photo() = ToProto(photo);
      return absl::OkStatus();
    });
  }

  grpc::Status CommitJob(grpc::ServerContext* context, const v1::CommitJobRequest* request,
                         v1::Job* response) override {
    return JobCall(context, request->job_id(), response,
                   [&](const User& caller, int64_t id) { return core_.CommitJob(caller, id); });
  }

  grpc::Status GetJob(grpc::ServerContext* context, const v1::GetJobRequest* request,
                      v1::GetJobResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(Job job, core_.GetJob(caller, job_id));
      *response->mutable_job() = ToProto(job, core_.UserName(job.owner_id));
      if (request->include_photos()) {
        SVBRDF_ASSIGN_OR_RETURN(std::vector<Photo> photos, core_.ListPhotos(caller, job_id));
        for (const Photo& photo : photos) *response->add_photos() = ToProto(photo);
      }
      return absl::OkStatus();
    });
  }

  grpc::Status ListJobs(grpc::ServerContext* context, const v1::ListJobsRequest* request,
                        v1::ListJobsResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(JobQuery query, JobQueryFromProto(*request));
      SVBRDF_ASSIGN_OR_RETURN(JobPage page, core_.ListJobs(caller, query, request->all_users()));
      for (const Job& job : page.jobs) {
        *response->add_jobs() = ToProto(job, core_.UserName(job.owner_id));
      }
      if (page.next_before_id != 0)
        response->set_next_page_token(absl::StrCat(page.next_before_id));
      return absl::OkStatus();
    });
  }

  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* context,
                                                   const v1::WatchJobRequest* request) override {
    return WatchReactor::Start(core_, context, *request);
  }

  grpc::Status CancelJob(grpc::ServerContext* context, const v1::CancelJobRequest* request,
                         v1::Job* response) override {
    return JobCall(context, request->job_id(), response,
                   [&](const User& caller, int64_t id) { return core_.CancelJob(caller, id); });
  }

  grpc::Status RetryJob(grpc::ServerContext* context, const v1::RetryJobRequest* request,
                        v1::Job* response) override {
    return JobCall(context, request->job_id(), response,
                   [&](const User& caller, int64_t id) { return core_.RetryJob(caller, id); });
  }

  grpc::Status DeleteJob(grpc::ServerContext* context, const v1::DeleteJobRequest* request,
                         v1::DeleteJobResponse*) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      return core_.DeleteJob(caller, job_id);
    });
  }

  grpc::Status DeletePhoto(grpc::ServerContext* context, const v1::DeletePhotoRequest* request,
                           v1::DeletePhotoResponse*) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      return core_.DeletePhoto(caller, job_id, request->name());
    });
  }

  grpc::Status ListArtifacts(grpc::ServerContext* context, const v1::ListArtifactsRequest* request,
                             v1::ListArtifactsResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(std::vector<Artifact> artifacts, core_.ListArtifacts(caller, job_id));
      for (const Artifact& artifact : artifacts) *response->add_artifacts() = ToProto(artifact);
      return absl::OkStatus();
    });
  }

  grpc::Status DownloadArtifact(grpc::ServerContext* context,
                                const v1::DownloadArtifactRequest* request,
                                grpc::ServerWriter<v1::DownloadArtifactResponse>* writer) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(Artifact artifact,
                              core_.GetArtifact(caller, job_id, request->name()));
      int64_t offset = request->offset();
      if (offset < 0 || offset > artifact.size_bytes) {
        return absl::OutOfRangeError(absl::StrCat("offset ", offset, " is outside artifact ",
                                                  artifact.name, " (", artifact.size_bytes,
                                                  " bytes)"));
      }
      bool first = true;
      do {
        if (context->IsCancelled()) return absl::CancelledError("download cancelled");
        SVBRDF_ASSIGN_OR_RETURN(std::string data,
                                core_.ReadBlob(artifact.sha256, offset, kMaxDownloadChunk));
        v1::DownloadArtifactResponse message;
        if (first) *message.mutable_artifact() = ToProto(artifact);
        first = false;
        message.set_offset(offset);
        offset += static_cast<int64_t>(data.size());
        message.set_data(std::move(data));
        if (!writer->Write(message)) return absl::CancelledError("the client went away");
      } while (offset < artifact.size_bytes);
      return absl::OkStatus();
    });
  }

  grpc::Status ServerInfo(grpc::ServerContext* context, const v1::ServerInfoRequest*,
                          v1::ServerInfoResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_RETURN_IF_ERROR(core_.CheckClient(caller));
      SVBRDF_ASSIGN_OR_RETURN(ServiceStats stats, core_.Stats());
      *response = ServerInfoToProto(core_.limits(), stats, caller, SVBRDF_VERSION);
      return absl::OkStatus();
    });
  }

 private:
  template <typename Fn>
  grpc::Status JobCall(grpc::ServerContext* context, const std::string& id, v1::Job* response,
                       Fn&& fn) {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(id, "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(Job job, fn(caller, job_id));
      *response = ToProto(job, core_.UserName(job.owner_id));
      return absl::OkStatus();
    });
  }

  ServiceCore& core_;
  std::shared_ptr<StallWatch> stall_watch_;
};

class AdminService final : public v1::Admin::Service {
 public:
  explicit AdminService(ServiceCore* core) : core_(*core) {}

  grpc::Status CreateUser(grpc::ServerContext* context, const v1::CreateUserRequest* request,
                          v1::User* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(
          User user, core_.CreateUser(caller, request->name(), FromProto(request->role())));
      *response = ToProto(user);
      return absl::OkStatus();
    });
  }

  grpc::Status ListUsers(grpc::ServerContext* context, const v1::ListUsersRequest*,
                         v1::ListUsersResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(std::vector<User> users, core_.ListUsers(caller));
      for (const User& user : users) *response->add_users() = ToProto(user);
      return absl::OkStatus();
    });
  }

  grpc::Status CreateToken(grpc::ServerContext* context, const v1::CreateTokenRequest* request,
                           v1::CreateTokenResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(auto token,
                              core_.CreateToken(caller, request->user(), request->label()));
      response->set_token(token.first);
      response->set_token_id(absl::StrCat(token.second.id));
      return absl::OkStatus();
    });
  }

  grpc::Status RevokeToken(grpc::ServerContext* context, const v1::RevokeTokenRequest* request,
                           v1::RevokeTokenResponse*) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t token_id, ParseId(request->token_id(), "token_id"));
      return core_.RevokeToken(caller, token_id);
    });
  }

 private:
  ServiceCore& core_;
};

class WorkerService final : public v1::WorkerService::Service {
 public:
  WorkerService(ServiceCore* core, std::shared_ptr<StallWatch> stall_watch)
      : core_(*core), stall_watch_(std::move(stall_watch)) {}

  grpc::Status AcquireLease(grpc::ServerContext* context, const v1::AcquireLeaseRequest* request,
                            v1::AcquireLeaseResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(std::optional<Job> job,
                              core_.AcquireLease(caller, request->worker_id(), request->wait_ms()));
      if (!job) return absl::OkStatus();
      v1::Lease* lease = response->mutable_lease();
      lease->set_job_id(absl::StrCat(job->id));
      lease->set_attempt(static_cast<uint32_t>(job->attempt));
      lease->set_expire_time_unix_ms(job->lease_expiry_ms);
      lease->set_heartbeat_interval_ms(static_cast<uint32_t>(core_.limits().lease_ms / 3));
      *lease->mutable_options() = OptionsToProto(JobOptions::FromJson(job->options_json));
      lease->set_job_name(job->name);
      SVBRDF_ASSIGN_OR_RETURN(std::vector<Photo> photos,
                              core_.LeasedPhotos(caller, job->id, job->attempt));
      for (const Photo& photo : photos) *lease->add_photos() = ToProto(photo);
      return absl::OkStatus();
    });
  }

  grpc::Status FetchPhoto(grpc::ServerContext* context, const v1::FetchPhotoRequest* request,
                          grpc::ServerWriter<v1::FetchPhotoResponse>* writer) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      SVBRDF_ASSIGN_OR_RETURN(
          std::vector<Photo> photos,
          core_.LeasedPhotos(caller, job_id, static_cast<int>(request->attempt())));
      const Photo* photo = nullptr;
      for (const Photo& p : photos) {
        if (p.name == request->name()) photo = &p;
      }
      if (photo == nullptr) {
        return absl::NotFoundError(
            absl::StrCat("photo ", request->name(), " of job ", job_id, " not found"));
      }
      int64_t offset = request->offset();
      if (offset < 0 || offset > photo->size_bytes) {
        return absl::OutOfRangeError("offset outside the photo");
      }
      do {
        if (context->IsCancelled()) return absl::CancelledError("fetch cancelled");
        SVBRDF_ASSIGN_OR_RETURN(std::string data,
                                core_.ReadBlob(photo->sha256, offset, kMaxDownloadChunk));
        v1::FetchPhotoResponse message;
        message.set_offset(offset);
        offset += static_cast<int64_t>(data.size());
        message.set_data(std::move(data));
        if (!writer->Write(message)) return absl::CancelledError("the worker went away");
      } while (offset < photo->size_bytes);
      return absl::OkStatus();
    });
  }

  grpc::Status Heartbeat(grpc::ServerContext* context, const v1::HeartbeatRequest* request,
                         v1::HeartbeatResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      const std::string progress =
          request->has_progress() ? ProgressToJson(request->progress()) : std::string();
      std::vector<std::string> lines(request->log_lines().begin(), request->log_lines().end());
      SVBRDF_ASSIGN_OR_RETURN(
          Job job,
          core_.Heartbeat(caller, job_id, static_cast<int>(request->attempt()), progress, lines));
      response->set_cancel(job.state == JobState::kCancelled);
      response->set_expire_time_unix_ms(job.lease_expiry_ms);
      return absl::OkStatus();
    });
  }

  grpc::Status UploadArtifact(grpc::ServerContext* context,
                              grpc::ServerReader<v1::UploadArtifactRequest>* reader,
                              v1::UploadArtifactResponse* response) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      v1::UploadArtifactRequest message;
      if (!reader->Read(&message) || !message.has_header()) {
        return absl::InvalidArgumentError("the first UploadArtifact message must be the header");
      }
      const v1::ArtifactHeader header = message.header();  // a copy: `message` is reused
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(header.job_id(), "job_id"));
      Artifact artifact{job_id,
                        static_cast<int>(header.attempt()),
                        header.artifact().name(),
                        header.artifact().media_type(),
                        header.artifact().size_bytes(),
                        header.artifact().sha256()};
      SVBRDF_ASSIGN_OR_RETURN(ArtifactUpload upload, core_.BeginArtifactUpload(caller, artifact));
      StallWatch::Watched watched(*stall_watch_, context);
      while (reader->Read(&message)) {
        watched.Touch();
        if (!message.has_chunk()) return absl::InvalidArgumentError("only chunks may follow");
        if (static_cast<int64_t>(message.chunk().size()) > core_.limits().max_chunk_bytes) {
          return absl::InvalidArgumentError("artifact chunk over the maximum chunk size");
        }
        if (upload.writer) SVBRDF_RETURN_IF_ERROR(upload.writer->Append(message.chunk()));
      }
      if (watched.TimedOut()) return StalledError(*stall_watch_);
      if (context->IsCancelled()) return absl::CancelledError("upload cancelled");
      SVBRDF_ASSIGN_OR_RETURN(Artifact stored, core_.FinishArtifactUpload(upload));
      *response->mutable_artifact() = ToProto(stored);
      return absl::OkStatus();
    });
  }

  grpc::Status CompleteJob(grpc::ServerContext* context, const v1::CompleteJobRequest* request,
                           v1::CompleteJobResponse*) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      return core_.CompleteJob(caller, job_id, static_cast<int>(request->attempt()));
    });
  }

  grpc::Status FailJob(grpc::ServerContext* context, const v1::FailJobRequest* request,
                       v1::FailJobResponse*) override {
    return Handle([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core_, context));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request->job_id(), "job_id"));
      if (request->reason().empty()) {
        return absl::InvalidArgumentError("FailJob needs a reason the user can act on");
      }
      return core_.FailJob(caller, job_id, static_cast<int>(request->attempt()), request->reason(),
                           request->retryable());
    });
  }

 private:
  ServiceCore& core_;
  std::shared_ptr<StallWatch> stall_watch_;
};

}  // namespace

std::vector<std::unique_ptr<grpc::Service>> MakeGrpcServices(ServiceCore* core,
                                                             int64_t upload_idle_timeout_ms) {
  auto stall_watch = std::make_shared<StallWatch>(upload_idle_timeout_ms);
  std::vector<std::unique_ptr<grpc::Service>> services;
  services.push_back(std::make_unique<ReconstructionService>(core, stall_watch));
  services.push_back(std::make_unique<AdminService>(core));
  services.push_back(std::make_unique<WorkerService>(core, stall_watch));
  return services;
}

std::vector<std::string> GrpcServiceNames() {
  return {v1::Reconstruction::service_full_name(), v1::Admin::service_full_name(),
          v1::WorkerService::service_full_name()};
}

}  // namespace svbrdf::server
