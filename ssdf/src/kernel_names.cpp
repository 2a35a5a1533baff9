// kernel_names.cpp — kernel names <-> ssdf::KernelType (ssdf/kernels.hpp;
// the command-line names of docs/architecture.md §9).
#include <ssdf/kernels.hpp>

#include <stdexcept>

namespace ssdf {

const char* to_string(KernelType kernel) {
  switch (kernel) {
    case KernelType::Random: return "random";
    case KernelType::Halton: return "halton";
    case KernelType::ExactImage: return "exact-image";
    case KernelType::Grid: return "grid";
    case KernelType::Directed: return "directed";
    case KernelType::XRay: return "xray";
    case KernelType::XRayBack: return "xray-back";
  }
  return "unknown";
}

KernelType kernel_from_string(const std::string& name) {
  for (KernelType k : {KernelType::Random, KernelType::Halton, KernelType::ExactImage, KernelType::Grid,
                       KernelType::Directed, KernelType::XRay, KernelType::XRayBack})
    if (name == to_string(k)) return k;
  throw std::invalid_argument("kernel: unknown name '" + name +
                              "' (expected random, halton, exact-image, grid, directed, xray or xray-back)");
}

}  // namespace ssdf
