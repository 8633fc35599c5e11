# Worker: pipeline stages (one folder, one library each), the pipeline driver and svbrdf-worker.
# Dependencies point one way: common <- stages (ingest, sfm, mvs, svbrdf) <- pipeline <- agent
# <- main.
add_subdirectory(ingest)
add_subdirectory(sfm)
add_subdirectory(region)  # where the object is (before mvs, which keeps only it)
add_subdirectory(mvs)
add_subdirectory(svbrdf)
add_subdirectory(export)  # glTF/OBJ/renders of a result (before pipeline, which calls it)
add_subdirectory(pipeline)
add_subdirectory(agent)  # svbrdf-worker serve: WorkerService client (links svbrdf_proto)
add_subdirectory(main)
