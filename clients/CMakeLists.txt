# clients: the oltsm tool, its client library, and the dataset library.
add_subdirectory(dataset)
