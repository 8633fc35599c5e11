# Tests on real photographs from ../shared/data (never copied into the repository). They skip
# when the data is absent; SVBRDF_TEST_DATA points them elsewhere.
set(SVBRDF_TEST_DATA "${PROJECT_SOURCE_DIR}/../shared/data"
    CACHE PATH "folder of real test captures (rodin-a/, ...); tests using it skip when absent")

# 12 photos of rodin-a through the whole pipeline (ingest -> sfm -> mvs, ~2 min on 2 cores).
add_test(NAME real_rodin_part
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rodin_part.sh $<TARGET_FILE:svbrdf-worker>
                 $<TARGET_FILE:svbrdf-eval> ${SVBRDF_TEST_DATA}
                 ${CMAKE_BINARY_DIR}/test-work/real_rodin_part)
set_tests_properties(real_rodin_part PROPERTIES LABELS "integration;slow" TIMEOUT 900
                                                SKIP_RETURN_CODE 77)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
