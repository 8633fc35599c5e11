# The check of a photo on arrival: worker/ingest's checks behind ServiceCore's PhotoChecker.
svbrdf_library(NAME svbrdf_server_photo_check
               SOURCES photo_check.cc
               DEPS svbrdf_server_service svbrdf_ingest)
