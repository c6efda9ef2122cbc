# The training data pipeline (window_dataset.h): causal windows, uint8 cache, augmentations.
target_sources(idm_datasets PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/window_dataset.cpp)
target_link_libraries(idm_datasets PRIVATE ${OpenCV_LIBS} Threads::Threads)
target_include_directories(idm_datasets PUBLIC ${OpenCV_INCLUDE_DIRS})
