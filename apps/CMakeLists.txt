add_subdirectory(idm)
