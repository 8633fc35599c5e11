// The server's check of a photo on arrival: the pipeline's own ingest checks
// (worker/ingest CheckPhoto: decodes, size, EXIF, exposure, saturation), so that the verdict a
// capture app gets at upload is the one the job's ingest will reach.
#pragma once

#include "server/service/service_core.h"
#include "worker/ingest/ingest.h"

namespace svbrdf::server {

// A PhotoChecker for ServiceCore::SetPhotoChecker with the pipeline's ingest options.
PhotoChecker MakeIngestPhotoChecker(const worker::IngestOptions& options = {});

}  // namespace svbrdf::server
