// Helpers shared by ssdf-client's subcommands; see commands.hpp.
#include "commands.hpp"

#include <vgr/format/render_files.hpp>

#include <cmath>
#include <fstream>
#include <sstream>

namespace ssdf_client {

using client::Error;


std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw Error(Error::Kind::Usage, p.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text_atomic(const fs::path& p, const std::string& text) {
  // vgr's atomic writer: PATH.part, renamed over PATH; a full disk is an
  // error naming the file, with no .part left behind.
  try {
    vgr::write_file_atomic(p, text);
  } catch (const std::exception& e) {
    throw Error(Error::Kind::Io, e.what());
  }
}

std::string name_of(const protocol::SceneInfo& info, uint32_t id) {
  for (const auto& o : info.objects)
    if (o.id == id) return o.name;
  return id ? "#" + std::to_string(id) : "none";
}

const protocol::ObjectEntry& object_of(const protocol::SceneInfo& si, uint32_t id, const std::string& what) {
  for (const auto& o : si.objects)
    if (o.id == id) return o;
  throw UsageError(what + ": object " + std::to_string(id) + " is not in the scene (see ssdf-client info)");
}

protocol::Vec3 parse_triple(const std::string& flag, const std::string& s) {
  protocol::Vec3 p{};
  std::string t = s;
  for (char& c : t)
    if (c == ',') c = ' ';
  std::istringstream ls(t);
  std::string extra;
  if (!(ls >> p[0] >> p[1] >> p[2]) || (ls >> extra)) throw UsageError(flag + " " + s + ": expected X,Y,Z");
  for (float v : p)
    if (!std::isfinite(v)) throw UsageError(flag + " " + s + ": not finite");
  return p;
}

void ask_for_truth(protocol::RenderRequest& request, const client::Client& client) {
  if (client.welcome().version >= 2) request.outputs |= protocol::kOutTruth;
}

}  // namespace ssdf_client
