// placeholder, replaced below
#include "import_internal.hpp"
namespace data_tools::import_detail {
void parse_ifc(const std::string& file, const std::filesystem::path&, ImportSink&) { fail(file, "IFC: not yet"); }
}
