# clients: the oltsm tool, its client library, and the dataset library.
add_subdirectory(dataset)
add_subdirectory(client)
add_subdirectory(eval)
add_subdirectory(perception)
add_subdirectory(oltsm)
add_subdirectory(load)
