# common: header-only helpers shared by libraries that must not depend on each
# other (DESIGN §1: ssdf/ may not include protocol/, client/ may not link
# ssdf/). Only tiny, dependency-free code belongs here.
add_library(common INTERFACE)
add_library(common::common ALIAS common)
target_include_directories(common INTERFACE include)
