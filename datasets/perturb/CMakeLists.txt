# perturb: the artifacts of generated videos applied to a dataset (`idm perturb`, docs/PERTURB.md):
# flicker, motion and defocus blur, frame drops/duplicates, JPEG blocking, smooth warps, ghosting;
# reads through formats' EpisodeSource, writes through EpisodeWriter, reuses synth's SAM-like mask
# corruption.
idm_add_library(NAME perturb
  SRCS perturb.cpp
  PUBLIC_DEPS idm::synth idm::formats
  PRIVATE_DEPS ${OpenCV_LIBS} Threads::Threads)
