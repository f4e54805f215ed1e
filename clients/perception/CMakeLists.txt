# oltsm::perception (issue 11, docs/PERCEPTION.md): robot-side object
# extraction — 2D detector boxes plus a depth image to 3D centres in the
# camera frame, with covariance, truncation flag and colour. Depends on
# oltsm::core and OpenCV (core, imgproc, imgcodecs, calib3d) only; the JSON
# adapters use the header-only nlohmann-json privately. The server never
# links it.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
# Visible to the tests, the benchmark and the oltsm tool in other directories.
set_target_properties(opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d PROPERTIES IMPORTED_GLOBAL TRUE)

add_library(oltsm_perception
  camera_model.cc
  colour.cc
  depth.cc
  detections.cc
  file_text.cc
  perception.cc
)
add_library(oltsm::perception ALIAS oltsm_perception)
target_include_directories(oltsm_perception PUBLIC ${OLTSM_SOURCE_ROOT})
target_include_directories(oltsm_perception SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(oltsm_perception
  PUBLIC oltsm::core opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
  PRIVATE nlohmann_json::nlohmann_json oltsm_warnings)
