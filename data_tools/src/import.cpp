// TEMPORARY: replaced by the importer implementation.
#include <data_tools/import.hpp>
namespace data_tools {
ImportReport import_files(const std::vector<std::filesystem::path>&, const std::filesystem::path&, const ImportOptions&,
                          const std::function<void(const std::string&)>&) {
  throw ImportError("import: not built yet");
}
}  // namespace data_tools
