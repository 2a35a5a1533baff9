// TEMPORARY: replaced by the factory generator.
#include <data_tools/factory.hpp>
namespace data_tools {
FactoryReport generate_factory(const std::filesystem::path&, const FactoryOptions&,
                               const std::function<void(const std::string&)>&) {
  throw std::runtime_error("generate-factory: not built yet");
}
}  // namespace data_tools
