# Worker: pipeline stages (one folder, one library each), the pipeline driver and svbrdf-worker.
# Dependencies point one way: common <- stages (ingest, sfm, mvs) <- pipeline <- main (and agent).
add_subdirectory(ingest)
add_subdirectory(sfm)
