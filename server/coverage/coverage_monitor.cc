#include "server/coverage/coverage_monitor.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <vector>

#include "absl/cleanup/cleanup.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/formats/colmap_model.h"
#include "common/image/image_io.h"
#include "common/logging/logging.h"
#include "common/status/status_macros.h"
#include "common/subprocess/subprocess.h"
#include "server/service/service_core.h"

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;

constexpr int64_t kSweepPeriodMs = 60'000;  // RemoveFinishedWorkspaces at most this often

fs::path Workspace(const CoverageMonitorOptions& options, int64_t job_id) {
  return fs::path(options.workspace_root) / absl::StrCat("job-", job_id);
}

// The copy's file name: by content, so that a retake under the same name is a new image to
// COLMAP and two names with the same bytes are one.
std::string CopyName(const Photo& photo) { return photo.sha256.substr(0, 32) + ".jpg"; }

// A small upright JPEG of the photo in `images_dir`, with the EXIF that gives COLMAP its focal
// length prior (the 35 mm equivalent survives resizing; the focal-plane fields do not).
absl::Status WriteSmallCopy(BlobStore& blobs, const Photo& photo, int max_size,
                            const fs::path& images_dir) {
  const std::string staged = StagePhotoFile(blobs, photo);
  if (staged.empty()) return absl::InternalError("no scratch space to read the photo");
  absl::Cleanup remove = [&] {
    std::error_code error;
    fs::remove_all(fs::path(staged).parent_path(), error);
  };
  common::ReadImageOptions read;
  read.apply_exif_orientation = true;
  SVBRDF_ASSIGN_OR_RETURN(common::FloatImage image, common::ReadImage(staged, nullptr, read));
  absl::StatusOr<common::ExifData> exif = common::ReadExif(staged);
  const int longer = std::max(image.width, image.height);
  if (longer > max_size) {
    image = common::Resize(image, std::max(1, image.width * max_size / longer),
                           std::max(1, image.height * max_size / longer));
  }
  common::WriteOptions write;
  if (exif.ok()) {
    write.exif = *exif;
    write.exif->orientation = 1;
    write.exif->focal_plane_x_resolution.reset();
    write.exif->focal_plane_y_resolution.reset();
    write.exif->focal_plane_resolution_unit.reset();
    write.exif->pixel_x_dimension = image.width;
    write.exif->pixel_y_dimension = image.height;
  }
  return common::WriteImage((images_dir / CopyName(photo)).string(), image, write);
}

absl::Status WriteList(const fs::path& path, const std::vector<std::string>& names) {
  std::ofstream out(path);
  for (const std::string& name : names) out << name << "\n";
  return out.flush() ? absl::OkStatus()
                     : absl::InternalError(absl::StrCat("cannot write ", path.string()));
}

// The largest model the mapper wrote under `sparse_dir` (empty when it found none).
common::SparseModel LargestModel(const fs::path& sparse_dir) {
  common::SparseModel best;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(sparse_dir, error)) {
    absl::StatusOr<common::SparseModel> model = common::ReadColmapModel(entry.path().string());
    if (model.ok() && model->images.size() > best.images.size()) best = *std::move(model);
  }
  return best;
}

}  // namespace

CoverageMonitor::CoverageMonitor(JobStore* jobs, BlobStore* blobs, ServiceCore* core,
                                 CoverageMonitorOptions options)
    : jobs_(jobs), blobs_(blobs), core_(core), options_(std::move(options)) {}

CoverageMonitor::~CoverageMonitor() { Stop(); }

void CoverageMonitor::Start() {
  std::lock_guard lock(mutex_);
  if (!thread_.joinable()) thread_ = std::thread([this] { Loop(); });
}

void CoverageMonitor::Stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  cancel_.Cancel();
  {
    std::lock_guard lock(mutex_);
    if (run_cancel_) run_cancel_->Cancel();
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void CoverageMonitor::JobChanged(int64_t job_id) {
  std::shared_ptr<common::CancelToken> running;
  {
    std::lock_guard lock(mutex_);
    if (running_job_ == job_id) running = run_cancel_;
  }
  if (running) {  // one read of the job, only when its run is in flight
    absl::StatusOr<Job> job = jobs_->GetJob(job_id);
    if (!job.ok() || job->state != JobState::kUploading) running->Cancel();
  }
  {
    std::lock_guard lock(mutex_);
    // First come, first served: a job that keeps receiving photos does not starve the others.
    if (std::find(pending_.begin(), pending_.end(), job_id) == pending_.end()) {
      pending_.push_back(job_id);
    }
  }
  wake_.notify_all();
}

void CoverageMonitor::Loop() {
  auto log = common::GetLogger("coverage");
  auto last_sweep = std::chrono::steady_clock::now();
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    wake_.wait_for(lock, std::chrono::milliseconds(kSweepPeriodMs),
                   [&] { return stopping_ || !pending_.empty(); });
    if (stopping_) break;
    // Swept on a timer of its own, so that a server busy with captures still sweeps.
    if (std::chrono::steady_clock::now() - last_sweep > std::chrono::milliseconds(kSweepPeriodMs)) {
      last_sweep = std::chrono::steady_clock::now();
      lock.unlock();
      RemoveFinishedWorkspaces();
      lock.lock();
    }
    if (pending_.empty()) continue;
    const int64_t job_id = pending_.front();
    pending_.pop_front();
    running_job_ = job_id;
    run_cancel_ = std::make_shared<common::CancelToken>();
    const std::shared_ptr<common::CancelToken> cancel = run_cancel_;
    lock.unlock();
    absl::StatusOr<CaptureCoverage> coverage = Update(job_id, *cancel);
    if (absl::IsCancelled(coverage.status()) && !cancel_.IsCancelled()) {
      coverage = Update(job_id, cancel_);  // closed meanwhile: removes the workspace
    }
    if (coverage.ok()) {
      log->info("job {}: coverage {} of {} photos registered, {} gaps", job_id,
                coverage->registered, coverage->photos, coverage->gaps.size());
    } else if (!absl::IsFailedPrecondition(coverage.status()) && !cancel_.IsCancelled()) {
      log->warn("job {}: no coverage summary: {}", job_id,
                std::string(coverage.status().message()));
    }
    lock.lock();
    running_job_ = 0;
    run_cancel_.reset();
  }
}

absl::StatusOr<CaptureCoverage> CoverageMonitor::Update(int64_t job_id) {
  return Update(job_id, cancel_);
}

absl::StatusOr<CaptureCoverage> CoverageMonitor::Update(int64_t job_id,
                                                        const common::CancelToken& cancel) {
  const fs::path workspace = Workspace(options_, job_id);
  std::error_code error;
  absl::StatusOr<Job> job = jobs_->GetJob(job_id);
  if (!job.ok() || job->state != JobState::kUploading) {
    fs::remove_all(workspace, error);
    return absl::FailedPreconditionError(absl::StrCat("job ", job_id, " is not open"));
  }
  SVBRDF_ASSIGN_OR_RETURN(std::vector<Photo> photos, jobs_->ListPhotos(job_id));
  const fs::path images = workspace / "images";
  fs::create_directories(images, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", images.string()));

  std::vector<std::string> names, copies, new_copies;
  std::map<std::string, std::string> name_of_copy;
  for (const Photo& photo : photos) {  // by name: capture order for cameras and phones
    if (!photo.complete() || !PhotoVerdict::FromJson(photo.verdict_json).accepted) continue;
    const std::string copy = CopyName(photo);
    if (!name_of_copy.emplace(copy, photo.name).second) continue;  // same bytes twice
    if (!fs::exists(images / copy)) {
      if (absl::Status written = WriteSmallCopy(*blobs_, photo, options_.max_image_size_px, images);
          !written.ok()) {
        common::GetLogger("coverage")
            ->warn("job {}: photo {} left out: {}", job_id, photo.name,
                   std::string(written.message()));
        continue;
      }
      new_copies.push_back(copy);
    }
    names.push_back(photo.name);
    copies.push_back(copy);
  }

  auto colmap = [&](const std::string& step, std::vector<std::string> args) -> absl::Status {
    common::SubprocessOptions sub;
    sub.argv = {options_.colmap_binary, step};
    sub.argv.insert(sub.argv.end(), args.begin(), args.end());
    sub.argv.insert(sub.argv.end(), {"--log_to_stderr", "1"});
    sub.env = common::kGlogToStderrEnv;
    sub.timeout_s = options_.step_timeout_s;
    sub.log_path = (workspace / (step + ".log")).string();
    sub.cancel = &cancel;
    absl::StatusOr<common::SubprocessResult> result = common::RunSubprocess(sub);
    if (!result.ok()) return result.status();
    if (result->cancelled) return absl::CancelledError("stopping");
    if (!result->Succeeded()) {
      return absl::InternalError(
          absl::StrCat("colmap ", step, " failed; last lines:\n", result->TailText()));
    }
    return absl::OkStatus();
  };
  const std::string database = (workspace / "database.db").string();
  if (!new_copies.empty()) {
    SVBRDF_RETURN_IF_ERROR(WriteList(workspace / "new.txt", new_copies));
    SVBRDF_RETURN_IF_ERROR(
        colmap("feature_extractor",
               {"--database_path", database, "--image_path", images.string(), "--image_list_path",
                (workspace / "new.txt").string(), "--SiftExtraction.use_gpu", "0",
                "--SiftExtraction.num_threads", "1", "--SiftExtraction.max_image_size",
                absl::StrCat(options_.max_image_size_px), "--SiftExtraction.max_num_features",
                absl::StrCat(options_.max_num_features)}));
    // Pairs matched in earlier runs are in the database already and are skipped.
    SVBRDF_RETURN_IF_ERROR(
        colmap("exhaustive_matcher", {"--database_path", database, "--SiftMatching.use_gpu", "0",
                                      "--SiftMatching.num_threads", "1"}));
  }
  common::SparseModel model;
  if (copies.size() >= 2) {
    const fs::path sparse = workspace / "sparse";
    fs::remove_all(sparse, error);
    fs::create_directories(sparse, error);
    SVBRDF_RETURN_IF_ERROR(WriteList(workspace / "current.txt", copies));
    const absl::Status mapped =
        colmap("mapper", {"--database_path", database, "--image_path", images.string(),
                          "--output_path", sparse.string(), "--image_list_path",
                          (workspace / "current.txt").string(), "--Mapper.num_threads", "1",
                          "--Mapper.init_min_tri_angle", "8", "--Mapper.extract_colors", "0"});
    if (absl::IsCancelled(mapped)) return mapped;
    // A mapper that finds no initial pair may fail: that is "nothing registers yet".
    if (mapped.ok()) model = LargestModel(sparse);
  }
  for (auto& [id, image] : model.images) image.name = name_of_copy[image.name];
  const CaptureCoverage coverage = SummarizeCoverage(model, names, options_.summary);
  SVBRDF_RETURN_IF_ERROR(core_->AddJobEvent(job_id, kEventCoverage, coverage.ToJson()));
  return coverage;
}

void CoverageMonitor::RemoveFinishedWorkspaces() {
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(options_.workspace_root, error)) {
    const std::string name = entry.path().filename().string();
    int64_t job_id = 0;
    if (name.rfind("job-", 0) != 0 || !absl::SimpleAtoi(name.substr(4), &job_id)) continue;
    absl::StatusOr<Job> job = jobs_->GetJob(job_id);
    if (absl::IsNotFound(job.status()) || (job.ok() && job->state != JobState::kUploading)) {
      std::error_code ignored;
      fs::remove_all(entry.path(), ignored);
    }
  }
}

}  // namespace svbrdf::server
