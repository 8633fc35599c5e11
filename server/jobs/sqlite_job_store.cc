#include "server/jobs/sqlite_job_store.h"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <optional>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/status/limit.h"
#include "common/status/status_macros.h"

namespace svbrdf::server {
namespace {

// Schema migrations: entry i brings the schema from version i to i + 1. Never edit an entry that
// has shipped; append a new one.
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE users (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  role TEXT NOT NULL CHECK (role IN ('user', 'admin', 'worker')),
  created_ms INTEGER NOT NULL,
  last_lease_seq INTEGER NOT NULL DEFAULT 0  -- fairness: when the user last got a lease
);
CREATE TABLE tokens (
  id INTEGER PRIMARY KEY,
  user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
  token_sha256 TEXT NOT NULL UNIQUE,  -- the secret itself is never stored
  label TEXT NOT NULL,
  created_ms INTEGER NOT NULL,
  revoked_ms INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE jobs (
  id INTEGER PRIMARY KEY,
  owner_id INTEGER NOT NULL REFERENCES users(id),
  name TEXT NOT NULL,
  state TEXT NOT NULL CHECK (state IN
      ('UPLOADING', 'QUEUED', 'RUNNING', 'SUCCEEDED', 'FAILED', 'CANCELLED')),
  options_json TEXT NOT NULL,
  priority INTEGER NOT NULL,
  attempt INTEGER NOT NULL DEFAULT 0,
  retry_cap INTEGER NOT NULL,
  max_attempts INTEGER NOT NULL,
  lease_expiry_ms INTEGER NOT NULL DEFAULT 0,
  worker_id TEXT NOT NULL DEFAULT '',
  failure_reason TEXT NOT NULL DEFAULT '',
  progress_json TEXT NOT NULL DEFAULT '',
  last_event_seq INTEGER NOT NULL DEFAULT 0,
  created_ms INTEGER NOT NULL,
  updated_ms INTEGER NOT NULL,
  queued_ms INTEGER NOT NULL DEFAULT 0,
  started_ms INTEGER NOT NULL DEFAULT 0,
  finished_ms INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX jobs_by_state ON jobs(state, owner_id);
CREATE INDEX jobs_by_owner ON jobs(owner_id, id);
CREATE TABLE photos (
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  name TEXT NOT NULL,
  size_bytes INTEGER NOT NULL,
  sha256 TEXT NOT NULL,
  committed_bytes INTEGER NOT NULL DEFAULT 0,
  created_ms INTEGER NOT NULL,
  PRIMARY KEY (job_id, name)
);
CREATE INDEX photos_by_sha256 ON photos(sha256);
CREATE TABLE events (
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  seq INTEGER NOT NULL,
  time_ms INTEGER NOT NULL,
  kind TEXT NOT NULL,
  payload_json TEXT NOT NULL,
  PRIMARY KEY (job_id, seq)
);
CREATE TABLE artifacts (
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  attempt INTEGER NOT NULL,
  name TEXT NOT NULL,
  media_type TEXT NOT NULL,
  size_bytes INTEGER NOT NULL,
  sha256 TEXT NOT NULL,
  created_ms INTEGER NOT NULL,
  PRIMARY KEY (job_id, name)
);
CREATE INDEX artifacts_by_sha256 ON artifacts(sha256);
CREATE TABLE counters (
  name TEXT PRIMARY KEY,
  value INTEGER NOT NULL
);
INSERT INTO counters VALUES ('lease_seq', 0);
)sql",
    // Job ids come from a counter that never goes back: a rowid alone would hand the id of a
    // deleted newest job to the next one.
    R"sql(
INSERT INTO counters (name, value) SELECT 'job_id', COALESCE(MAX(id), 0) FROM jobs;
)sql",
    // The check on arrival of each photo (schema 3).
    R"sql(
ALTER TABLE photos ADD COLUMN verdict_json TEXT NOT NULL DEFAULT '';
)sql",
    // Idempotent creates: the client's request id, unique per owner (schema 4).
    R"sql(
ALTER TABLE jobs ADD COLUMN request_id TEXT NOT NULL DEFAULT '';
CREATE UNIQUE INDEX jobs_by_request ON jobs(owner_id, request_id) WHERE request_id != '';
)sql",
};

absl::Status SqliteError(sqlite3* db, int rc, absl::string_view what) {
  const std::string message = absl::StrCat(what, ": ", sqlite3_errmsg(db));
  switch (rc & 0xff) {
    case SQLITE_FULL:
      return common::LimitExceeded(
          common::kLimitDisk,
          absl::StrCat("job database: the disk is full (", message, "); free space and retry"));
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::UnavailableError(absl::StrCat("job database busy (", message, "); retry"));
    case SQLITE_CONSTRAINT:
      return absl::AlreadyExistsError(message);
    default:
      return absl::InternalError(absl::StrCat("job database: ", message));
  }
}

// A prepared statement; binds are 1-based as in SQLite.
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    rc_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr);
  }
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  template <typename... Args>
  Stmt& Bind(const Args&... args) {
    int index = 1;
    (BindOne(index++, args), ...);
    return *this;
  }
  // True when a row is available, false when done.
  absl::StatusOr<bool> Step() {
    if (rc_ != SQLITE_OK) return SqliteError(db_, rc_, "prepare");
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    return SqliteError(db_, rc, "step");
  }
  absl::Status Run() {
    absl::StatusOr<bool> row;
    do {
      row = Step();
      if (!row.ok()) return row.status();
    } while (*row);
    return absl::OkStatus();
  }
  int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  double Double(int col) const { return sqlite3_column_double(stmt_, col); }
  std::string Text(int col) const {
    const auto* text = sqlite3_column_text(stmt_, col);
    return text ? std::string(reinterpret_cast<const char*>(text)) : std::string();
  }

 private:
  void BindOne(int i, int64_t v) { Check(sqlite3_bind_int64(stmt_, i, v)); }
  void BindOne(int i, int v) { Check(sqlite3_bind_int64(stmt_, i, v)); }
  void BindOne(int i, bool v) { Check(sqlite3_bind_int64(stmt_, i, v ? 1 : 0)); }
  void BindOne(int i, const std::string& v) {
    Check(sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  void BindOne(int i, std::string_view v) {
    Check(sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  void BindOne(int i, const char* v) { BindOne(i, std::string_view(v)); }
  void Check(int rc) {
    if (rc != SQLITE_OK && rc_ == SQLITE_OK) rc_ = rc;
  }

  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  int rc_ = SQLITE_OK;
};

constexpr const char* kJobColumns =
    "j.id, j.owner_id, j.name, j.state, j.options_json, j.priority, j.attempt, j.retry_cap, "
    "j.max_attempts, j.lease_expiry_ms, j.worker_id, j.failure_reason, j.progress_json, "
    "j.last_event_seq, j.created_ms, j.updated_ms, j.queued_ms, j.started_ms, j.finished_ms, "
    "(SELECT COUNT(*) FROM photos p WHERE p.job_id = j.id), "
    "(SELECT COUNT(*) FROM photos p WHERE p.job_id = j.id AND p.committed_bytes = p.size_bytes), "
    "(SELECT COALESCE(SUM(p.size_bytes), 0) FROM photos p WHERE p.job_id = j.id)";

Job ReadJob(const Stmt& s) {
  Job job;
  job.id = s.Int(0);
  job.owner_id = s.Int(1);
  job.name = s.Text(2);
  job.state = JobStateFromName(s.Text(3)).value_or(JobState::kFailed);
  job.options_json = s.Text(4);
  job.priority = static_cast<int>(s.Int(5));
  job.attempt = static_cast<int>(s.Int(6));
  job.retry_cap = static_cast<int>(s.Int(7));
  job.max_attempts = static_cast<int>(s.Int(8));
  job.lease_expiry_ms = s.Int(9);
  job.worker_id = s.Text(10);
  job.failure_reason = s.Text(11);
  job.progress_json = s.Text(12);
  job.last_event_seq = s.Int(13);
  job.created_ms = s.Int(14);
  job.updated_ms = s.Int(15);
  job.queued_ms = s.Int(16);
  job.started_ms = s.Int(17);
  job.finished_ms = s.Int(18);
  job.photo_count = static_cast<int>(s.Int(19));
  job.photos_complete = static_cast<int>(s.Int(20));
  job.photo_bytes = s.Int(21);
  return job;
}

User ReadUser(const Stmt& s) {
  return User{s.Int(0), s.Text(1), RoleFromName(s.Text(2)).value_or(Role::kUser), s.Int(3)};
}

Photo ReadPhoto(const Stmt& s) {
  return Photo{s.Int(0), s.Text(1), s.Int(2), s.Text(3), s.Int(4), s.Text(5)};
}

Artifact ReadArtifact(const Stmt& s) {
  return Artifact{s.Int(0), static_cast<int>(s.Int(1)), s.Text(2), s.Text(3), s.Int(4), s.Text(5)};
}

constexpr const char* kUserColumns = "id, name, role, created_ms";
constexpr const char* kPhotoColumns =
    "job_id, name, size_bytes, sha256, committed_bytes, verdict_json";
constexpr const char* kArtifactColumns = "job_id, attempt, name, media_type, size_bytes, sha256";

}  // namespace

absl::StatusOr<std::unique_ptr<SqliteJobStore>> SqliteJobStore::Open(const std::string& path,
                                                                     Clock clock) {
  // The database holds token hashes and every user's jobs: owner-only, like the blobs. SQLite
  // gives its -wal and -shm files the database file's mode.
  const bool on_disk = !path.empty() && path != ":memory:";
  if (on_disk) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600);
    if (fd < 0) {
      return absl::PermissionDeniedError(absl::StrCat("cannot open the job database ", path, ": ",
                                                      std::strerror(errno),
                                                      "; check the data directory's owner"));
    }
    const bool private_mode = ::fchmod(fd, 0600) == 0;
    ::close(fd);
    if (!private_mode) {
      return absl::PermissionDeniedError(absl::StrCat(
          "cannot make the job database ", path, " private (chmod 0600): ", std::strerror(errno)));
    }
  }
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(
      path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    absl::Status status = SqliteError(db, rc, absl::StrCat("open ", path));
    sqlite3_close(db);
    return status;
  }
  std::unique_ptr<SqliteJobStore> store(new SqliteJobStore(db, std::move(clock)));
  sqlite3_busy_timeout(db, 5000);
  SVBRDF_RETURN_IF_ERROR(store->Exec("PRAGMA journal_mode = WAL"));
  if (on_disk) {
    // Files left by an older server that created them 0644.
    for (const char* suffix : {"-wal", "-shm"}) (void)::chmod((path + suffix).c_str(), 0600);
  }
  SVBRDF_RETURN_IF_ERROR(store->Exec("PRAGMA synchronous = FULL"));
  SVBRDF_RETURN_IF_ERROR(store->Exec("PRAGMA foreign_keys = ON"));
  SVBRDF_RETURN_IF_ERROR(common::Annotate(store->Migrate(), path));
  return store;
}

SqliteJobStore::~SqliteJobStore() { sqlite3_close(db_); }

absl::Status SqliteJobStore::Exec(const char* sql) {
  char* error = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &error);
  sqlite3_free(error);
  if (rc != SQLITE_OK) return SqliteError(db_, rc, "exec");
  return absl::OkStatus();
}

template <typename Fn>
auto SqliteJobStore::WriteTxn(Fn&& body) -> decltype(body()) {
  SVBRDF_RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE"));
  auto result = body();
  if (!result.ok()) {
    (void)Exec("ROLLBACK");
    return result;
  }
  absl::Status commit = Exec("COMMIT");
  if (!commit.ok()) {
    (void)Exec("ROLLBACK");
    return commit;
  }
  return result;
}

absl::Status SqliteJobStore::Migrate() {
  std::lock_guard lock(mutex_);
  SVBRDF_RETURN_IF_ERROR(
      Exec("CREATE TABLE IF NOT EXISTS schema_migrations (version INTEGER PRIMARY KEY, "
           "applied_ms INTEGER NOT NULL)"));
  {
    Stmt s(db_, "SELECT COALESCE(MAX(version), 0) FROM schema_migrations");
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    schema_version_ = row ? static_cast<int>(s.Int(0)) : 0;
  }
  const int latest = static_cast<int>(std::size(kMigrations));
  if (schema_version_ > latest) {
    return absl::FailedPreconditionError(absl::StrCat("database schema version ", schema_version_,
                                                      " is newer than this server (", latest,
                                                      "); run a newer svbrdf-server"));
  }
  for (int v = schema_version_; v < latest; ++v) {
    SVBRDF_RETURN_IF_ERROR(WriteTxn([&]() -> absl::Status {
      SVBRDF_RETURN_IF_ERROR(Exec(kMigrations[v]));
      return Stmt(db_, "INSERT INTO schema_migrations (version, applied_ms) VALUES (?, ?)")
          .Bind(int64_t{v + 1}, clock_())
          .Run();
    }));
    schema_version_ = v + 1;
  }
  return absl::OkStatus();
}

// ---- Users and tokens ----

absl::StatusOr<User> SqliteJobStore::CreateUser(const std::string& name, Role role) {
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckUserName(name));
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<User> {
    {
      Stmt s(db_, "SELECT 1 FROM users WHERE name = ?");
      SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(name).Step());
      if (exists) return absl::AlreadyExistsError(absl::StrCat("user '", name, "' exists"));
    }
    const int64_t now = clock_();
    SVBRDF_RETURN_IF_ERROR(Stmt(db_, "INSERT INTO users (name, role, created_ms) VALUES (?, ?, ?)")
                               .Bind(name, RoleName(role), now)
                               .Run());
    return User{sqlite3_last_insert_rowid(db_), name, role, now};
  });
}

absl::StatusOr<User> SqliteJobStore::GetUser(int64_t user_id) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, absl::StrCat("SELECT ", kUserColumns, " FROM users WHERE id = ?").c_str());
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(user_id).Step());
  if (!row) return absl::NotFoundError(absl::StrCat("no user with id ", user_id));
  return ReadUser(s);
}

absl::StatusOr<User> SqliteJobStore::FindUser(const std::string& name) {
  std::lock_guard lock(mutex_);
  Stmt s(db_, absl::StrCat("SELECT ", kUserColumns, " FROM users WHERE name = ?").c_str());
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(name).Step());
  if (!row) return absl::NotFoundError(absl::StrCat("no user named '", name, "'"));
  return ReadUser(s);
}

absl::StatusOr<std::vector<User>> SqliteJobStore::ListUsers() {
  std::lock_guard lock(mutex_);
  Stmt s(db_, absl::StrCat("SELECT ", kUserColumns, " FROM users ORDER BY id").c_str());
  std::vector<User> users;
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    if (!row) break;
    users.push_back(ReadUser(s));
  }
  return users;
}

absl::StatusOr<TokenInfo> SqliteJobStore::AddToken(int64_t user_id, const std::string& token_sha256,
                                                   const std::string& label) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<TokenInfo> {
    {
      Stmt s(db_, "SELECT 1 FROM users WHERE id = ?");
      SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(user_id).Step());
      if (!exists) return absl::NotFoundError(absl::StrCat("no user with id ", user_id));
    }
    {
      Stmt s(db_, "SELECT 1 FROM tokens WHERE token_sha256 = ?");
      SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(token_sha256).Step());
      if (exists) return absl::AlreadyExistsError("token already registered");
    }
    const int64_t now = clock_();
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_,
             "INSERT INTO tokens (user_id, token_sha256, label, created_ms) VALUES (?, ?, ?, ?)")
            .Bind(user_id, token_sha256, label, now)
            .Run());
    return TokenInfo{sqlite3_last_insert_rowid(db_), user_id, label, now, false};
  });
}

absl::StatusOr<User> SqliteJobStore::Authenticate(const std::string& token_sha256) {
  std::lock_guard lock(mutex_);
  Stmt s(db_,
         "SELECT u.id, u.name, u.role, u.created_ms FROM tokens t JOIN users u ON u.id = "
         "t.user_id WHERE t.token_sha256 = ? AND t.revoked_ms = 0");
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(token_sha256).Step());
  if (!row)
    return absl::UnauthenticatedError("unknown or revoked token; ask an admin for a new one");
  return ReadUser(s);
}

absl::Status SqliteJobStore::RevokeToken(int64_t token_id) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::Status {
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE tokens SET revoked_ms = ? WHERE id = ? AND revoked_ms = 0")
            .Bind(clock_(), token_id)
            .Run());
    Stmt s(db_, "SELECT 1 FROM tokens WHERE id = ?");
    SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(token_id).Step());
    if (!exists) return absl::NotFoundError(absl::StrCat("no token with id ", token_id));
    return absl::OkStatus();
  });
}

// ---- Jobs ----

absl::StatusOr<Job> SqliteJobStore::LoadJobLocked(int64_t job_id) {
  Stmt s(db_, absl::StrCat("SELECT ", kJobColumns, " FROM jobs j WHERE j.id = ?").c_str());
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(job_id).Step());
  if (!row) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  return ReadJob(s);
}

absl::StatusOr<int64_t> SqliteJobStore::AppendEventLocked(int64_t job_id, std::string_view kind,
                                                          const std::string& payload_json) {
  const int64_t now = clock_();
  SVBRDF_RETURN_IF_ERROR(
      Stmt(db_, "UPDATE jobs SET last_event_seq = last_event_seq + 1 WHERE id = ?")
          .Bind(job_id)
          .Run());
  if (sqlite3_changes(db_) == 0)
    return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  SVBRDF_RETURN_IF_ERROR(Stmt(db_,
                              "INSERT INTO events (job_id, seq, time_ms, kind, payload_json) "
                              "SELECT id, last_event_seq, ?, ?, ? FROM jobs WHERE id = ?")
                             .Bind(now, kind, payload_json, job_id)
                             .Run());
  if (kind == kEventProgress) {
    SVBRDF_RETURN_IF_ERROR(Stmt(db_, "UPDATE jobs SET progress_json = ? WHERE id = ?")
                               .Bind(payload_json, job_id)
                               .Run());
  }
  Stmt s(db_, "SELECT last_event_seq FROM jobs WHERE id = ?");
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(job_id).Step());
  (void)row;
  return s.Int(0);
}

absl::Status SqliteJobStore::SetStateLocked(const Job& job, JobState to,
                                            const std::string& reason) {
  const int64_t now = clock_();
  const bool failure = to == JobState::kFailed || to == JobState::kCancelled;
  SVBRDF_RETURN_IF_ERROR(
      Stmt(db_,
           "UPDATE jobs SET state = ?, updated_ms = ?, "
           "queued_ms = CASE WHEN ? THEN ? ELSE queued_ms END, "
           "finished_ms = CASE WHEN ? THEN ? ELSE finished_ms END, "
           "failure_reason = CASE WHEN ? THEN ? ELSE failure_reason END WHERE id = ?")
          .Bind(JobStateName(to), now, to == JobState::kQueued, now, IsTerminal(to), now, failure,
                reason, job.id)
          .Run());
  return AppendEventLocked(job.id, kEventState,
                           job_rules::StatePayload(job.state, to, job.attempt, reason))
      .status();
}

absl::StatusOr<Job> SqliteJobStore::CreateJob(const NewJob& new_job) {
  if (new_job.retry_cap < 1) return absl::InvalidArgumentError("retry_cap must be >= 1");
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    {
      Stmt s(db_, "SELECT 1 FROM users WHERE id = ?");
      SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(new_job.owner_id).Step());
      if (!exists) return absl::NotFoundError(absl::StrCat("no user with id ", new_job.owner_id));
    }
    if (!new_job.request_id.empty()) {
      Stmt s(db_, "SELECT id FROM jobs WHERE owner_id = ? AND request_id = ?");
      SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(new_job.owner_id, new_job.request_id).Step());
      if (exists) return LoadJobLocked(s.Int(0));  // a retry of that create
    }
    const int64_t now = clock_();
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE counters SET value = value + 1 WHERE name = 'job_id'").Run());
    int64_t id = 0;
    {
      Stmt s(db_, "SELECT value FROM counters WHERE name = 'job_id'");
      SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
      if (!row) return absl::InternalError("job database: the job_id counter is missing");
      id = s.Int(0);
    }
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_,
             "INSERT INTO jobs (id, owner_id, name, state, options_json, priority, retry_cap, "
             "max_attempts, created_ms, updated_ms, request_id) VALUES (?, ?, ?, 'UPLOADING', ?, "
             "?, ?, ?, ?, ?, ?)")
            .Bind(id, new_job.owner_id, new_job.name, new_job.options_json, new_job.priority,
                  new_job.retry_cap, new_job.retry_cap, now, now, new_job.request_id)
            .Run());
    SVBRDF_RETURN_IF_ERROR(
        AppendEventLocked(id, kEventState,
                          job_rules::StatePayload(std::nullopt, JobState::kUploading, 0, "created"))
            .status());
    return LoadJobLocked(id);
  });
}

absl::StatusOr<Job> SqliteJobStore::GetJob(int64_t job_id) {
  std::lock_guard lock(mutex_);
  return LoadJobLocked(job_id);
}

absl::StatusOr<JobPage> SqliteJobStore::ListJobs(const JobQuery& query) {
  if (query.limit < 1 || query.limit > 1000) {
    return absl::InvalidArgumentError("page size must be 1..1000");
  }
  std::string sql = absl::StrCat("SELECT ", kJobColumns, " FROM jobs j WHERE j.id < ?");
  if (query.owner_id) absl::StrAppend(&sql, " AND j.owner_id = ", *query.owner_id);
  if (!query.states.empty()) {
    std::vector<std::string> names;
    for (JobState s : query.states) names.push_back(absl::StrCat("'", JobStateName(s), "'"));
    absl::StrAppend(&sql, " AND j.state IN (", absl::StrJoin(names, ", "), ")");
  }
  absl::StrAppend(&sql, " ORDER BY j.id DESC LIMIT ?");
  std::lock_guard lock(mutex_);
  Stmt s(db_, sql.c_str());
  s.Bind(query.before_id > 0 ? query.before_id : INT64_MAX, int64_t{query.limit} + 1);
  JobPage page;
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    if (!row) break;
    if (static_cast<int>(page.jobs.size()) == query.limit) {
      page.next_before_id = page.jobs.back().id;
      break;
    }
    page.jobs.push_back(ReadJob(s));
  }
  return page;
}

absl::StatusOr<Job> SqliteJobStore::CommitJob(int64_t job_id, const UserLimits& limits) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    std::vector<Photo> photos;
    {
      Stmt s(db_,
             absl::StrCat("SELECT ", kPhotoColumns, " FROM photos WHERE job_id = ? ORDER BY name")
                 .c_str());
      s.Bind(job_id);
      while (true) {
        SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
        if (!row) break;
        photos.push_back(ReadPhoto(s));
      }
    }
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckCommit(job, photos));
    SVBRDF_ASSIGN_OR_RETURN(UserUsage usage, UsageLocked(job.owner_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckActiveJobs(job, usage.active_jobs, limits));
    SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, JobState::kQueued, "committed"));
    return LoadJobLocked(job_id);
  });
}

absl::StatusOr<Job> SqliteJobStore::CancelJob(int64_t job_id, const std::string& reason) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckCancel(job));
    SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, JobState::kCancelled, reason));
    return LoadJobLocked(job_id);
  });
}

absl::StatusOr<Job> SqliteJobStore::RetryJob(int64_t job_id, const UserLimits& limits) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckRetry(job));
    SVBRDF_ASSIGN_OR_RETURN(UserUsage usage, UsageLocked(job.owner_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckActiveJobs(job, usage.active_jobs, limits));
    SVBRDF_RETURN_IF_ERROR(Stmt(db_,
                                "UPDATE jobs SET max_attempts = attempt + retry_cap, "
                                "failure_reason = '', finished_ms = 0 WHERE id = ?")
                               .Bind(job_id)
                               .Run());
    SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, JobState::kQueued, "retried by its owner"));
    return LoadJobLocked(job_id);
  });
}

absl::StatusOr<std::vector<std::string>> SqliteJobStore::DeleteJob(int64_t job_id) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<std::vector<std::string>> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckDelete(job));
    std::set<std::string> hashes;
    {
      Stmt s(db_,
             "SELECT sha256 FROM photos WHERE job_id = ?1 UNION SELECT sha256 FROM artifacts "
             "WHERE job_id = ?1");
      s.Bind(job_id);
      while (true) {
        SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
        if (!row) break;
        hashes.insert(s.Text(0));
      }
    }
    SVBRDF_RETURN_IF_ERROR(Stmt(db_, "DELETE FROM jobs WHERE id = ?").Bind(job_id).Run());
    std::vector<std::string> unreferenced;
    for (const std::string& sha : hashes) {
      Stmt s(db_,
             "SELECT EXISTS (SELECT 1 FROM photos WHERE sha256 = ?1) OR "
             "EXISTS (SELECT 1 FROM artifacts WHERE sha256 = ?1)");
      SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(sha).Step());
      if (row && s.Int(0) == 0) unreferenced.push_back(sha);
    }
    return unreferenced;
  });
}

absl::StatusOr<bool> SqliteJobStore::BlobReferenced(const std::string& sha256) {
  std::lock_guard lock(mutex_);
  Stmt s(db_,
         "SELECT EXISTS (SELECT 1 FROM photos WHERE sha256 = ?1) OR "
         "EXISTS (SELECT 1 FROM artifacts WHERE sha256 = ?1)");
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(sha256).Step());
  return row && s.Int(0) != 0;
}

absl::StatusOr<QueueStats> SqliteJobStore::GetQueueStats() {
  std::lock_guard lock(mutex_);
  Stmt s(db_,
         "SELECT COALESCE(SUM(state = 'QUEUED'), 0), COALESCE(SUM(state = 'RUNNING'), 0) FROM jobs "
         "WHERE state IN ('QUEUED', 'RUNNING')");
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
  (void)row;
  QueueStats stats{static_cast<int>(s.Int(0)), static_cast<int>(s.Int(1)), {}};
  Stmt by_state(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool more, by_state.Step());
    if (!more) break;
    if (auto state = JobStateFromName(by_state.Text(0))) {
      stats.by_state[*state] = static_cast<int>(by_state.Int(1));
    }
  }
  return stats;
}

absl::StatusOr<UserUsage> SqliteJobStore::GetUserUsage(int64_t user_id) {
  std::lock_guard lock(mutex_);
  return UsageLocked(user_id);
}

absl::StatusOr<UserUsage> SqliteJobStore::UsageLocked(int64_t user_id) {
  Stmt s(db_,
         "SELECT (SELECT COALESCE(SUM(p.size_bytes), 0) FROM photos p JOIN jobs j ON j.id = "
         "p.job_id WHERE j.owner_id = ?1), (SELECT COUNT(*) FROM jobs WHERE owner_id = ?1 AND "
         "state IN ('QUEUED', 'RUNNING'))");
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(user_id).Step());
  (void)row;
  return UserUsage{s.Int(0), static_cast<int>(s.Int(1))};
}

// ---- Photos ----

absl::StatusOr<Photo> SqliteJobStore::DeclarePhoto(int64_t job_id, const std::string& name,
                                                   int64_t size_bytes, const std::string& sha256,
                                                   const UserLimits& limits) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Photo> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(job));
    std::optional<Photo> existing;
    {
      Stmt s(db_,
             absl::StrCat("SELECT ", kPhotoColumns, " FROM photos WHERE job_id = ? AND name = ?")
                 .c_str());
      SVBRDF_ASSIGN_OR_RETURN(bool exists, s.Bind(job_id, name).Step());
      if (exists) existing = ReadPhoto(s);
    }
    SVBRDF_ASSIGN_OR_RETURN(bool stored, OwnerHasBytesLocked(job.owner_id, sha256, size_bytes));
    const int64_t now = clock_();
    if (existing && existing->size_bytes == size_bytes && existing->sha256 == sha256) {
      if (!existing->complete() && stored) {
        SVBRDF_RETURN_IF_ERROR(
            Stmt(db_,
                 "UPDATE photos SET committed_bytes = size_bytes WHERE job_id = ? AND name = ?")
                .Bind(job_id, name)
                .Run());
        existing->committed_bytes = size_bytes;
      }
      return *existing;
    }
    if (existing && existing->complete()) {
      return absl::AlreadyExistsError(absl::StrCat(
          "photo ", name, " of job ", job_id,
          " is already uploaded with other contents; give the new photo another name"));
    }
    SVBRDF_ASSIGN_OR_RETURN(UserUsage usage, UsageLocked(job.owner_id));
    SVBRDF_RETURN_IF_ERROR(
        job_rules::CheckPhotoQuota(job, !existing, job.photo_count, usage.photo_bytes,
                                   existing ? existing->size_bytes : 0, size_bytes, limits));
    const int64_t committed = stored ? size_bytes : 0;
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_,
             "INSERT OR REPLACE INTO photos (job_id, name, size_bytes, sha256, committed_bytes, "
             "created_ms) VALUES (?, ?, ?, ?, ?, ?)")
            .Bind(job_id, name, size_bytes, sha256, committed, now)
            .Run());
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE jobs SET updated_ms = ? WHERE id = ?").Bind(now, job_id).Run());
    return Photo{job_id, name, size_bytes, sha256, committed, ""};
  });
}

absl::StatusOr<bool> SqliteJobStore::OwnerHasBytesLocked(int64_t owner_id,
                                                         const std::string& sha256,
                                                         int64_t size_bytes) {
  Stmt s(db_,
         "SELECT EXISTS (SELECT 1 FROM photos p JOIN jobs j ON j.id = p.job_id WHERE p.sha256 = ? "
         "AND p.size_bytes = ? AND p.committed_bytes = p.size_bytes AND j.owner_id = ?)");
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(sha256, size_bytes, owner_id).Step());
  return row && s.Int(0) != 0;
}

absl::StatusOr<Photo> SqliteJobStore::CompletePhoto(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Photo> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(job));
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE photos SET committed_bytes = size_bytes WHERE job_id = ? AND name = ?")
            .Bind(job_id, name)
            .Run());
    if (sqlite3_changes(db_) == 0) {
      return absl::NotFoundError(absl::StrCat("photo ", name, " of job ", job_id, " not found"));
    }
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE jobs SET updated_ms = ? WHERE id = ?").Bind(clock_(), job_id).Run());
    Stmt s(db_, absl::StrCat("SELECT ", kPhotoColumns, " FROM photos WHERE job_id = ? AND name = ?")
                    .c_str());
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(job_id, name).Step());
    (void)row;
    return ReadPhoto(s);
  });
}

absl::StatusOr<Photo> SqliteJobStore::SetPhotoVerdict(int64_t job_id, const std::string& name,
                                                      const std::string& sha256,
                                                      const std::string& verdict_json) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Photo> {
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE photos SET verdict_json = ? WHERE job_id = ? AND name = ? AND sha256 = ?")
            .Bind(verdict_json, job_id, name, sha256)
            .Run());
    if (sqlite3_changes(db_) == 0) {
      return absl::NotFoundError(
          absl::StrCat("photo ", name, " of job ", job_id, " not found with these contents"));
    }
    SVBRDF_ASSIGN_OR_RETURN(Photo photo, PhotoLocked(job_id, name));
    SVBRDF_RETURN_IF_ERROR(
        AppendEventLocked(job_id, kEventPhoto, job_rules::PhotoPayload(photo, false)).status());
    return photo;
  });
}

absl::StatusOr<Photo> SqliteJobStore::DeletePhoto(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Photo> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(job));
    SVBRDF_ASSIGN_OR_RETURN(Photo photo, PhotoLocked(job_id, name));
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "DELETE FROM photos WHERE job_id = ? AND name = ?").Bind(job_id, name).Run());
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE jobs SET updated_ms = ? WHERE id = ?").Bind(clock_(), job_id).Run());
    SVBRDF_RETURN_IF_ERROR(
        AppendEventLocked(job_id, kEventPhoto, job_rules::PhotoPayload(photo, true)).status());
    return photo;
  });
}

absl::StatusOr<Photo> SqliteJobStore::PhotoLocked(int64_t job_id, const std::string& name) {
  Stmt s(
      db_,
      absl::StrCat("SELECT ", kPhotoColumns, " FROM photos WHERE job_id = ? AND name = ?").c_str());
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(job_id, name).Step());
  if (!row) {
    return absl::NotFoundError(absl::StrCat("photo ", name, " of job ", job_id, " not found"));
  }
  return ReadPhoto(s);
}

absl::StatusOr<Photo> SqliteJobStore::GetPhoto(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  SVBRDF_RETURN_IF_ERROR(LoadJobLocked(job_id).status());
  return PhotoLocked(job_id, name);
}

absl::StatusOr<std::vector<Photo>> SqliteJobStore::ListPhotos(int64_t job_id) {
  std::lock_guard lock(mutex_);
  SVBRDF_RETURN_IF_ERROR(LoadJobLocked(job_id).status());
  Stmt s(db_, absl::StrCat("SELECT ", kPhotoColumns, " FROM photos WHERE job_id = ? ORDER BY name")
                  .c_str());
  s.Bind(job_id);
  std::vector<Photo> photos;
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    if (!row) break;
    photos.push_back(ReadPhoto(s));
  }
  return photos;
}

// ---- Events ----

absl::StatusOr<Event> SqliteJobStore::AppendEvent(int64_t job_id, std::string_view kind,
                                                  const std::string& payload_json) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Event> {
    SVBRDF_ASSIGN_OR_RETURN(int64_t seq, AppendEventLocked(job_id, kind, payload_json));
    Stmt s(db_, "SELECT time_ms FROM events WHERE job_id = ? AND seq = ?");
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(job_id, seq).Step());
    (void)row;
    return Event{job_id, seq, s.Int(0), std::string(kind), payload_json};
  });
}

absl::StatusOr<int64_t> SqliteJobStore::AppendEvents(int64_t job_id,
                                                     const std::vector<NewEvent>& events) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<int64_t> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    int64_t seq = job.last_event_seq;
    for (const NewEvent& event : events) {
      SVBRDF_ASSIGN_OR_RETURN(seq, AppendEventLocked(job_id, event.kind, event.payload_json));
    }
    return seq;
  });
}

absl::StatusOr<std::vector<Event>> SqliteJobStore::ListEvents(int64_t job_id, int64_t after_seq,
                                                              int limit) {
  std::lock_guard lock(mutex_);
  SVBRDF_RETURN_IF_ERROR(LoadJobLocked(job_id).status());
  Stmt s(db_,
         "SELECT job_id, seq, time_ms, kind, payload_json FROM events WHERE job_id = ? AND seq > ? "
         "ORDER BY seq LIMIT ?");
  s.Bind(job_id, after_seq, int64_t{limit});
  std::vector<Event> events;
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    if (!row) break;
    events.push_back(Event{s.Int(0), s.Int(1), s.Int(2), s.Text(3), s.Text(4)});
  }
  return events;
}

// ---- Leases ----

absl::StatusOr<std::optional<Job>> SqliteJobStore::AcquireLease(const std::string& worker_id,
                                                                int64_t lease_ms) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<std::optional<Job>> {
    int64_t job_id = 0;
    {
      // Fairness first (fewest running jobs, then longest since the owner's last lease), then
      // priority, then age, so that one user's many jobs cannot starve another's (docs/DESIGN.md,
      // "The service").
      Stmt s(db_,
             "SELECT j.id FROM jobs j JOIN users u ON u.id = j.owner_id WHERE j.state = 'QUEUED' "
             "ORDER BY (SELECT COUNT(*) FROM jobs r WHERE r.owner_id = j.owner_id AND r.state = "
             "'RUNNING'), u.last_lease_seq, j.priority DESC, j.queued_ms, j.id LIMIT 1");
      SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
      if (!row) return std::optional<Job>();
      job_id = s.Int(0);
    }
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    const int64_t now = clock_();
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_, "UPDATE counters SET value = value + 1 WHERE name = 'lease_seq'").Run());
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_,
             "UPDATE users SET last_lease_seq = (SELECT value FROM counters WHERE name = "
             "'lease_seq') WHERE id = ?")
            .Bind(job.owner_id)
            .Run());
    SVBRDF_RETURN_IF_ERROR(Stmt(db_,
                                "UPDATE jobs SET attempt = attempt + 1, worker_id = ?, "
                                "started_ms = ?, lease_expiry_ms = ?, progress_json = '' "
                                "WHERE id = ?")
                               .Bind(worker_id, now, now + lease_ms, job_id)
                               .Run());
    SVBRDF_RETURN_IF_ERROR(Stmt(db_, "DELETE FROM artifacts WHERE job_id = ?").Bind(job_id).Run());
    job.attempt += 1;
    SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, JobState::kRunning,
                                          absl::StrCat("leased by worker '", worker_id, "'")));
    SVBRDF_ASSIGN_OR_RETURN(Job leased, LoadJobLocked(job_id));
    return std::optional<Job>(std::move(leased));
  });
}

absl::StatusOr<Job> SqliteJobStore::RenewLease(int64_t job_id, int attempt, int64_t lease_ms) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(job, attempt, /*allow_cancelled=*/true));
    if (job.state != JobState::kRunning) return job;
    SVBRDF_RETURN_IF_ERROR(Stmt(db_, "UPDATE jobs SET lease_expiry_ms = ? WHERE id = ?")
                               .Bind(clock_() + lease_ms, job_id)
                               .Run());
    return LoadJobLocked(job_id);
  });
}

absl::StatusOr<Job> SqliteJobStore::CompleteJob(int64_t job_id, int attempt) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(job, attempt, /*allow_cancelled=*/false));
    SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, JobState::kSucceeded, "completed"));
    return LoadJobLocked(job_id);
  });
}

absl::StatusOr<Job> SqliteJobStore::FailJob(int64_t job_id, int attempt, const std::string& reason,
                                            bool retryable) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Job> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(job, attempt, /*allow_cancelled=*/false));
    const bool requeue = retryable && job.attempt < job.max_attempts;
    SVBRDF_RETURN_IF_ERROR(
        SetStateLocked(job, requeue ? JobState::kQueued : JobState::kFailed, reason));
    return LoadJobLocked(job_id);
  });
}

absl::StatusOr<std::vector<Job>> SqliteJobStore::ExpireLeases() {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<std::vector<Job>> {
    SVBRDF_ASSIGN_OR_RETURN(
        std::vector<int64_t> ids,
        IdsLocked("SELECT id FROM jobs WHERE state = 'RUNNING' AND lease_expiry_ms < ?", clock_()));
    std::vector<Job> changed;
    for (int64_t id : ids) {
      SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(id));
      const bool requeue = job.attempt < job.max_attempts;
      SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, requeue ? JobState::kQueued : JobState::kFailed,
                                            job_rules::LeaseExpiredReason(job)));
      SVBRDF_ASSIGN_OR_RETURN(Job after, LoadJobLocked(id));
      changed.push_back(std::move(after));
    }
    return changed;
  });
}

absl::StatusOr<std::vector<Job>> SqliteJobStore::ExpireOpenJobs(int64_t idle_before_ms,
                                                                const std::string& reason) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<std::vector<Job>> {
    SVBRDF_ASSIGN_OR_RETURN(
        std::vector<int64_t> ids,
        IdsLocked("SELECT id FROM jobs WHERE state = 'UPLOADING' AND updated_ms < ?",
                  idle_before_ms));
    std::vector<Job> changed;
    for (int64_t id : ids) {
      SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(id));
      SVBRDF_RETURN_IF_ERROR(SetStateLocked(job, JobState::kCancelled, reason));
      SVBRDF_ASSIGN_OR_RETURN(Job after, LoadJobLocked(id));
      changed.push_back(std::move(after));
    }
    return changed;
  });
}

absl::StatusOr<std::vector<int64_t>> SqliteJobStore::IdsLocked(const char* sql, int64_t value) {
  Stmt s(db_, sql);
  s.Bind(value);
  std::vector<int64_t> ids;
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    if (!row) break;
    ids.push_back(s.Int(0));
  }
  return ids;
}

// ---- Artifacts ----

absl::StatusOr<Artifact> SqliteJobStore::AddArtifact(const Artifact& artifact) {
  std::lock_guard lock(mutex_);
  return WriteTxn([&]() -> absl::StatusOr<Artifact> {
    SVBRDF_ASSIGN_OR_RETURN(Job job, LoadJobLocked(artifact.job_id));
    SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(job, artifact.attempt, /*allow_cancelled=*/false));
    SVBRDF_RETURN_IF_ERROR(
        Stmt(db_,
             "INSERT OR REPLACE INTO artifacts (job_id, attempt, name, media_type, size_bytes, "
             "sha256, created_ms) VALUES (?, ?, ?, ?, ?, ?, ?)")
            .Bind(artifact.job_id, artifact.attempt, artifact.name, artifact.media_type,
                  artifact.size_bytes, artifact.sha256, clock_())
            .Run());
    SVBRDF_RETURN_IF_ERROR(
        AppendEventLocked(artifact.job_id, kEventArtifact, job_rules::ArtifactPayload(artifact))
            .status());
    return artifact;
  });
}

absl::StatusOr<std::vector<Artifact>> SqliteJobStore::ListArtifacts(int64_t job_id) {
  std::lock_guard lock(mutex_);
  SVBRDF_RETURN_IF_ERROR(LoadJobLocked(job_id).status());
  Stmt s(db_,
         absl::StrCat("SELECT ", kArtifactColumns, " FROM artifacts WHERE job_id = ? ORDER BY name")
             .c_str());
  s.Bind(job_id);
  std::vector<Artifact> artifacts;
  while (true) {
    SVBRDF_ASSIGN_OR_RETURN(bool row, s.Step());
    if (!row) break;
    artifacts.push_back(ReadArtifact(s));
  }
  return artifacts;
}

absl::StatusOr<Artifact> SqliteJobStore::GetArtifact(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  SVBRDF_RETURN_IF_ERROR(LoadJobLocked(job_id).status());
  Stmt s(db_,
         absl::StrCat("SELECT ", kArtifactColumns, " FROM artifacts WHERE job_id = ? AND name = ?")
             .c_str());
  SVBRDF_ASSIGN_OR_RETURN(bool row, s.Bind(job_id, name).Step());
  if (!row) {
    return absl::NotFoundError(absl::StrCat("artifact ", name, " of job ", job_id, " not found"));
  }
  return ReadArtifact(s);
}

}  // namespace svbrdf::server
