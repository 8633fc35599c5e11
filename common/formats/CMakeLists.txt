# svbrdf_formats: the project's file formats.
#   colmap_model  COLMAP 3.8 sparse models, text and binary (depends on svbrdf_camera only)
#   native_model  the native model directory of docs/FORMATS.md (mesh, materials, cameras,
#                 flash)
# To add a format, append its sources and the libraries it needs to the two lists below
# (e.g. native_model.cc with svbrdf_mesh svbrdf_brdf svbrdf_render nlohmann_json::nlohmann_json),
# and its test to the tests at the end.
set(SVBRDF_FORMATS_SOURCES colmap_model.cc native_model.cc)
set(SVBRDF_FORMATS_DEPS svbrdf_camera svbrdf_status svbrdf_mesh svbrdf_brdf svbrdf_render
    nlohmann_json::nlohmann_json)

svbrdf_library(NAME svbrdf_formats SOURCES ${SVBRDF_FORMATS_SOURCES} DEPS ${SVBRDF_FORMATS_DEPS})

# Runs the real `colmap model_converter` when colmap is on PATH (skips otherwise): ~0.1 s.
svbrdf_test(NAME colmap_model_test SOURCES colmap_model_test.cc LIBS svbrdf_formats)
svbrdf_test(NAME native_model_test SOURCES native_model_test.cc LIBS svbrdf_formats svbrdf_shapes)
