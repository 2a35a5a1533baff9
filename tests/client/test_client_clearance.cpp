// ssdf-client clearance and the client library's clearance call against the
// real ssdfd (the shared two-box scene of client_fixture.hpp: unit boxes 0.3 m
// apart along x): the report's fields, statuses against --previous, groups,
// bad usage.
#include "client_fixture.hpp"

#include <client/bcf.hpp>
#include <client/clearance_findings.hpp>

#include <vgr/format/png.hpp>

#include <zip.h>

#ifdef SSDF_HAVE_SSDFD

namespace {

using namespace client_test;

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

TEST(ClientClearance, LibraryCallReturnsThePairWithBothWitnesses) {
  Server& s = shared_server();
  ASSERT_FALSE(s.address.empty());
  client::Client c = client::Client::connect(opts(s));
  protocol::ClearanceRequest req;
  req.threshold_m = 0.35f;
  int progress = 0;
  const protocol::ClearanceResult r = c.clearance(req, [&](const protocol::ClearanceProgress& p) {
    EXPECT_LE(p.chunk_pairs_done, p.chunk_pairs_total);
    ++progress;
  });
  EXPECT_GE(progress, 1);
  ASSERT_EQ(r.pairs.size(), 1u);
  const auto& p = r.pairs[0];
  EXPECT_EQ(p.a, 1u);
  EXPECT_EQ(p.b, 2u);
  EXPECT_NEAR(p.distance_m, 0.3f, 2e-4f);
  EXPECT_NEAR(p.witness_a[0], 0.5f, 2e-4f);
  EXPECT_NEAR(p.witness_b[0], 0.8f, 2e-4f);
  EXPECT_TRUE(r.complete);
  EXPECT_GT(r.error_bound_m, 0.0f);
  EXPECT_NE(r.stats_json.find("candidate_chunk_pairs"), std::string::npos);

  // Below the gap: nothing.
  req.threshold_m = 0.25f;
  EXPECT_TRUE(c.clearance(req).pairs.empty());
  // The server refuses what is wrong, then serves on.
  req.set_a = {42};
  try {
    c.clearance(req);
    ADD_FAILURE() << "an unknown object was accepted";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.code(), protocol::ErrorCode::UnknownObject) << e.what();
  }
  req.set_a.clear();
  req.threshold_m = std::nanf("");
  try {
    c.clearance(req);
    ADD_FAILURE() << "a NaN threshold was accepted";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.code(), protocol::ErrorCode::InvalidValue) << e.what();
  }
  EXPECT_EQ(c.scene_info().objects.size(), 2u);
}

TEST(ClientClearance, PosesArePerSession) {
  Server& s = shared_server();
  client::Client moved = client::Client::connect(opts(s));
  client::Client still = client::Client::connect(opts(s));
  // box_b 0.25 m closer: 0.05 m from box_a, in this session only.
  std::array<float, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -0.25f, 0, 0, 1};
  moved.set_object_transform(2, m);
  protocol::ClearanceRequest req;
  req.threshold_m = 0.1f;
  const auto r = moved.clearance(req);
  ASSERT_EQ(r.pairs.size(), 1u);
  EXPECT_NEAR(r.pairs[0].distance_m, 0.05f, 2e-4f);
  EXPECT_TRUE(still.clearance(req).pairs.empty());
}

TEST(ClientClearance, CliWritesTheReportAndTracksStatuses) {
  Server& s = shared_server();
  const fs::path run1 = work_dir() / "clearance_1", run2 = work_dir() / "clearance_2",
                 run3 = work_dir() / "clearance_3";
  CmdResult r = sh(cli(s) + " clearance --threshold 350 --out " + run1.string());
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = read_json(run1 / "clearance.json");
  EXPECT_FLOAT_EQ(j["threshold_m"].get<float>(), 0.35f);
  ASSERT_EQ(j["pairs"].size(), 1u);
  const auto& p = j["pairs"][0];
  EXPECT_EQ(p["objects"], nlohmann::json::array({1, 2}));
  EXPECT_EQ(p["object_names"], nlohmann::json::array({"box_a", "box_b"}));
  EXPECT_NEAR(p["distance_m"].get<float>(), 0.3f, 2e-4f);
  EXPECT_EQ(p["kind"], "clearance");
  EXPECT_EQ(p["status"], "new");
  EXPECT_EQ(p["group"], 1);
  const auto wa = p["witness_a"].get<std::vector<float>>(), wb = p["witness_b"].get<std::vector<float>>();
  EXPECT_NEAR(std::hypot(wa[0] - wb[0], wa[1] - wb[1], wa[2] - wb[2]), p["distance_m"].get<float>(), 1e-5f);
  ASSERT_EQ(j["groups"].size(), 1u);
  EXPECT_EQ(j["groups"][0]["name"], "box_a vs box_b");
  EXPECT_TRUE(j["complete"].get<bool>());
  EXPECT_TRUE(j.contains("error_bound_m"));
  std::ifstream csv(run1 / "clearance.csv");
  std::string header, row;
  std::getline(csv, header);
  std::getline(csv, row);
  EXPECT_EQ(header.rfind("group,status,kind,distance_m,object_a,object_b,name_a,name_b", 0), 0u) << header;
  EXPECT_EQ(row.rfind("1,new,clearance,", 0), 0u) << row;

  // Again against the first run: active. Then with a clearance below the
  // gap: the pair is resolved, carried with its old distance.
  r = sh(cli(s) + " clearance --threshold 350 --out " + run2.string() + " --previous " +
         (run1 / "clearance.json").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(read_json(run2 / "clearance.json")["pairs"][0]["status"], "active");
  r = sh(cli(s) + " clearance --threshold 100 --out " + run3.string() + " --previous " +
         (run2 / "clearance.json").string());
  ASSERT_EQ(r.code, 0) << r.err;
  j = read_json(run3 / "clearance.json");
  ASSERT_EQ(j["pairs"].size(), 1u);
  EXPECT_EQ(j["pairs"][0]["status"], "resolved");
  EXPECT_TRUE(j["pairs"][0]["group"].is_null());
  EXPECT_NEAR(j["pairs"][0]["distance_m"].get<float>(), 0.3f, 2e-4f);
}

TEST(ClientClearance, CliRefusesBadUsage) {
  Server& s = shared_server();
  CmdResult r = sh(cli(s) + " clearance --out " + (work_dir() / "x").string());
  EXPECT_EQ(r.code, 2) << "missing --threshold";
  r = sh(cli(s) + " clearance --threshold 10 --out " + (work_dir() / "x").string() + " --a no_such_object");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("no_such_object"), std::string::npos) << r.err;
  const fs::path bad = write_file("not_a_report.json", "{\"foo\": 1}");
  r = sh(cli(s) + " clearance --threshold 10 --out " + (work_dir() / "x").string() + " --previous " + bad.string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("not a clearance report"), std::string::npos) << r.err;
}

// One file of a zip, or empty.
std::vector<uint8_t> zip_entry(const fs::path& zip_path, const std::string& name) {
  int err = 0;
  zip_t* z = zip_open(zip_path.c_str(), ZIP_RDONLY, &err);
  if (!z) return {};
  std::vector<uint8_t> out;
  zip_stat_t st;
  if (zip_stat(z, name.c_str(), 0, &st) == 0) {
    if (zip_file_t* f = zip_fopen(z, name.c_str(), 0)) {
      out.resize(size_t(st.size));
      if (zip_fread(f, out.data(), st.size) != zip_int64_t(st.size)) out.clear();
      zip_fclose(f);
    }
  }
  zip_close(z);
  return out;
}

TEST(ClientClearance, BcfReadBackByAnIndependentReader) {
  Server& s = shared_server();
  if (std::system("python3 -c 'from bcf import bcfxml' 2>/dev/null") != 0)
    GTEST_SKIP() << "python3 lacks bcf-client (scripts/install-deps.sh pip-installs it): BCF not checked";
  for (const std::string version : {"2.1", "3.0"}) {
    const fs::path out = work_dir() / ("bcf_" + version), file = out / "findings.bcfzip";
    CmdResult r = sh(cli(s) + " clearance --threshold 350 --out " + out.string() + " --bcf " + file.string() +
                     " --bcf-version " + version);
    ASSERT_EQ(r.code, 0) << r.err;
    r = sh("python3 " + std::string(SSDF_SOURCE_DIR) + "/tests/client/check_bcf.py " + file.string() + " " +
           (out / "clearance.json").string() + " " + version);
    EXPECT_EQ(r.code, 0) << r.out << r.err;
    EXPECT_EQ(r.out.rfind("OK 1 topics, 1 pairs", 0), 0u) << r.out;
    // The snapshot is the server's image of the view with the segment drawn
    // (its end dots are magenta, a colour the colour map never makes).
    const std::string topic = client::guid_from("group:box_a|box_b;");
    const std::vector<uint8_t> png = zip_entry(file, topic + "/snapshot.png");
    ASSERT_FALSE(png.empty()) << "no snapshot for topic " << topic;
    int w = 0, h = 0;
    const std::vector<uint8_t> rgba = vgr::decode_png(png, w, h);
    EXPECT_EQ(w, 640);
    EXPECT_GE(h, 480);
    size_t magenta = 0, lit = 0;
    for (size_t i = 0; i + 3 < rgba.size(); i += 4) {
      magenta += rgba[i] == 255 && rgba[i + 1] == 0 && rgba[i + 2] == 220;
      lit += rgba[i] + rgba[i + 1] + rgba[i + 2] > 60;
    }
    EXPECT_GT(magenta, 20u);
    EXPECT_GT(lit, size_t(w) * size_t(h) / 20);  // not a blank image
  }
}

// A reviewer's IFC model end to end: authored with ifcopenshell.api
// (tests/data_tools/ifc_author.py), imported by ssdf-data, served by its own
// ssdfd, analysed by ssdf-client clearance: the findings carry the IFC
// GlobalIds, and the BCF's components select the elements by IfcGuid.
TEST(ClientClearance, IfcFindingsPointBackAtTheSourceElements) {
  const std::string python = std::string(SSDF_SOURCE_DIR) + "/.venv/bin/python3";
  ASSERT_TRUE(fs::exists(python)) << python << " missing: run scripts/install-deps.sh (the ifcopenshell venv)";
  const fs::path dir = work_dir() / "ifc_review", ifc = dir / "hall.ifc", pkg = dir / "pkg";
  fs::create_directories(dir);
  ASSERT_EQ(std::system((python + " " + SSDF_SOURCE_DIR + "/tests/data_tools/ifc_author.py " + ifc.string() +
                         " </dev/null >/dev/null").c_str()),
            0);
  CmdResult r = sh(std::string(SSDF_BIN_DIR) + "/ssdf-data import " + ifc.string() + " --out " + pkg.string());
  ASSERT_EQ(r.code, 0) << r.err;
  ssdf_test::SsdfdProcess srv(std::string(SSDF_BIN_DIR) + "/ssdfd", pkg, {});
  ASSERT_FALSE(srv.address.empty());
  const fs::path out = dir / "report", bcf = dir / "hall.bcfzip";
  // 30 mm: the pipe segments' 20 mm gaps (P1-P2, P2-P3), not the columns' 0.25 m.
  r = sh(cli() + " --quiet --server " + srv.address + " clearance --threshold 30 --out " + out.string() + " --bcf " +
         bcf.string() + " --bcf-per-pair");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = read_json(out / "clearance.json");
  ASSERT_EQ(j["pairs"].size(), 2u) << j.dump(2);
  for (const auto& p : j["pairs"]) {
    EXPECT_NEAR(p["distance_m"].get<float>(), 0.02f, 1e-3f);
    for (int k = 0; k < 2; ++k) {
      const std::string name = p["object_names"][k], gid = p["object_source_ids"][k];
      EXPECT_EQ(gid.size(), 22u) << name;
      EXPECT_NE(name.find("[" + gid + "]"), std::string::npos) << name << " vs " << gid;
    }
    // The topic of this pair selects both elements by their GlobalIds.
    const std::string na = p["object_names"][0], nb = p["object_names"][1];
    const std::string topic = client::guid_from("pair:" + (na < nb ? na + "|" + nb : nb + "|" + na));
    const std::vector<uint8_t> vp = zip_entry(bcf, topic + "/viewpoint.bcfv");
    ASSERT_FALSE(vp.empty()) << "no viewpoint for " << na << " - " << nb;
    const std::string xml(vp.begin(), vp.end());
    for (int k = 0; k < 2; ++k)
      EXPECT_NE(xml.find("IfcGuid=\"" + p["object_source_ids"][k].get<std::string>() + "\""), std::string::npos)
          << xml;
  }
}

TEST(ClientClearance, GuidsAreStableAndWellFormed) {
  const std::string g = client::guid_from("group:a|b;");
  EXPECT_EQ(g, client::guid_from("group:a|b;"));
  EXPECT_NE(g, client::guid_from("group:a|c;"));
  ASSERT_EQ(g.size(), 36u);
  EXPECT_EQ(g[14], '4');  // version 4 layout
  EXPECT_TRUE(g[19] == '8' || g[19] == '9' || g[19] == 'a' || g[19] == 'b');
}

TEST(ClientClearance, GroupsMergeNearbyFindings) {
  // Three findings: two 0.4 m apart (one group at a 1 m radius), one 5 m away.
  protocol::ClearanceResult r;
  r.threshold_m = 0.1f;
  r.pairs = {{1, 2, 0.01f, {0, 0, 0}, {0.01f, 0, 0}, protocol::ClearanceKind::Clearance},
             {1, 3, 0.02f, {0.4f, 0, 0}, {0.42f, 0, 0}, protocol::ClearanceKind::Clearance},
             {4, 5, 0.0f, {5, 0, 0}, {5, 0, 0}, protocol::ClearanceKind::Hard}};
  protocol::SceneInfo si;
  for (uint32_t id = 1; id <= 5; ++id) si.objects.push_back({id, "o" + std::to_string(id), "static"});
  const client::Findings f = client::make_findings(r, si, 1.0f);
  ASSERT_EQ(f.groups.size(), 2u);
  EXPECT_EQ(f.findings[0].kind, "hard");  // sorted by distance
  EXPECT_EQ(f.groups[0].name, "o4 vs o5");
  EXPECT_EQ(f.groups[1].name, "o1 vs o2, o3");
  EXPECT_EQ(f.groups[1].findings.size(), 2u);
  EXPECT_EQ(client::make_findings(r, si, 0.1f).groups.size(), 3u);
}

}  // namespace

#endif  // SSDF_HAVE_SSDFD
