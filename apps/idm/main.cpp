// idm: the StableIDM Toolkit command line. All commands live in the idm_cli library.
#include "apps/idm/cli.h"

int main(int argc, char** argv) { return idm::cli::Main(argc, argv); }
