# One test binary for the storage layer; every test works on real files under
# ${CMAKE_CURRENT_BINARY_DIR}/tmp (the build tree's disk, never tmpfs).
add_executable(oltsm_storage_tests
  batch_codec_test.cc
  catalog_test.cc
  crash_test.cc
  fault_vfs.cc
  map_store_test.cc
  migrations_test.cc
  power_loss_test.cc
  redo_log_test.cc
)
target_compile_definitions(oltsm_storage_tests PRIVATE
  OLTSM_STORAGE_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
target_link_libraries(oltsm_storage_tests PRIVATE oltsm::storage GTest::gtest_main oltsm_warnings)
gtest_discover_tests(oltsm_storage_tests TEST_PREFIX "storage." DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 120)

# storage/allocator.h against jemalloc, linked as oltsm-server links it
# (the other test binaries keep glibc's malloc). Not built without it.
if(OLTSM_SERVER_MALLOC)
  add_executable(oltsm_allocator_tests allocator_test.cc)
  target_link_libraries(oltsm_allocator_tests PRIVATE oltsm::storage GTest::gtest_main ${OLTSM_SERVER_MALLOC}
                        oltsm_warnings)
  gtest_discover_tests(oltsm_allocator_tests TEST_PREFIX "storage." DISCOVERY_TIMEOUT 60)
endif()
