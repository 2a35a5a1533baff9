// vgr/memory_budget.hpp: the memory limit from (fake) cgroup files, and the
// default budgets derived from it.
#include <vgr/memory_budget.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

namespace fs = std::filesystem;

namespace {

constexpr uint64_t kMiB = 1ull << 20, kGiB = 1ull << 30;

// A fake /proc/self/{cgroup,mountinfo} and cgroup mounts under a temporary root.
class FakeCgroups : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("vgr_memory_budget_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_ / "proc");
    files_.self_cgroup = root_ / "proc" / "cgroup";
    files_.mountinfo = root_ / "proc" / "mountinfo";
    files_.root = root_;
  }
  void TearDown() override { fs::remove_all(root_); }
  void write(const fs::path& rel, const std::string& text) {
    const fs::path p = root_ / rel;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
  }
  fs::path root_;
  vgr::MemoryProbeFiles files_;
};

constexpr const char* kV2Mountinfo = "30 23 0:26 / /sys/fs/cgroup rw,nosuid - cgroup2 cgroup2 rw,nsdelegate\n";
constexpr const char* kV1Mountinfo =
    "32 23 0:29 / /sys/fs/cgroup rw,relatime - tmpfs tmpfs rw,mode=755\n"
    "33 32 0:30 / /sys/fs/cgroup/cpu rw,relatime - cgroup cgroup rw,cpu\n"
    "36 32 0:33 / /sys/fs/cgroup/memory rw,relatime shared:7 - cgroup cgroup rw,memory\n"
    "42 32 0:39 / /sys/fs/cgroup/unified rw,relatime - cgroup2 cgroup2 rw\n";

}  // namespace

TEST_F(FakeCgroups, NoCgroupFilesGivePhysicalMemory) {
  const vgr::MemoryLimit m = vgr::probe_memory_limit(16 * kGiB, files_);
  EXPECT_EQ(m.bytes, 16 * kGiB);
  EXPECT_NE(m.source.find("physical memory"), std::string::npos) << m.source;
}

TEST_F(FakeCgroups, V2LimitOfAnAncestorBoundsTheProcess) {
  write("proc/mountinfo", kV2Mountinfo);
  write("proc/cgroup", "0::/kubepods/pod1/ctr\n");
  write("sys/fs/cgroup/kubepods/pod1/ctr/memory.max", "max\n");           // no limit of its own
  write("sys/fs/cgroup/kubepods/pod1/memory.max", "4294967296\n");        // the pod's: 4 GiB
  write("sys/fs/cgroup/kubepods/memory.max", "8589934592\n");
  write("sys/fs/cgroup/memory.max", "max\n");                             // the mount's (root cgroup's)
  write("sys/fs/memory.max", "1024\n");                                   // above the mount: never read
  const vgr::MemoryLimit m = vgr::probe_memory_limit(16 * kGiB, files_);
  EXPECT_EQ(m.bytes, 4 * kGiB);
  EXPECT_NE(m.source.find("cgroup v2 memory.max"), std::string::npos) << m.source;
  EXPECT_NE(m.source.find("pod1"), std::string::npos) << m.source;
}

TEST_F(FakeCgroups, V2LimitAbovePhysicalMemoryIsIgnored) {
  write("proc/mountinfo", kV2Mountinfo);
  write("proc/cgroup", "0::/user.slice\n");
  write("sys/fs/cgroup/user.slice/memory.max", std::to_string(64 * kGiB) + "\n");
  const vgr::MemoryLimit m = vgr::probe_memory_limit(16 * kGiB, files_);
  EXPECT_EQ(m.bytes, 16 * kGiB);
  EXPECT_NE(m.source.find("physical"), std::string::npos) << m.source;
}

TEST_F(FakeCgroups, V1LimitAndUnlimitedValue) {
  write("proc/mountinfo", kV1Mountinfo);
  write("proc/cgroup", "4:memory:/docker/abc\n1:cpu:/docker/abc\n0::/\n");
  write("sys/fs/cgroup/memory/docker/abc/memory.limit_in_bytes", "2147483648\n");
  write("sys/fs/cgroup/memory/docker/memory.limit_in_bytes", "9223372036854771712\n");  // v1 "unlimited"
  write("sys/fs/cgroup/cpu/docker/abc/memory.limit_in_bytes", "1\n");  // not the memory hierarchy
  vgr::MemoryLimit m = vgr::probe_memory_limit(16 * kGiB, files_);
  EXPECT_EQ(m.bytes, 2 * kGiB);
  EXPECT_NE(m.source.find("cgroup v1 memory.limit_in_bytes"), std::string::npos) << m.source;

  write("sys/fs/cgroup/memory/docker/abc/memory.limit_in_bytes", "9223372036854771712\n");
  m = vgr::probe_memory_limit(16 * kGiB, files_);
  EXPECT_EQ(m.bytes, 16 * kGiB) << m.source;
}

TEST_F(FakeCgroups, NamespacedMountStripsItsRoot) {
  // Inside a container with a cgroup namespace the mount's root is the
  // container's cgroup: /proc/self/cgroup's path lies under it.
  write("proc/mountinfo", "30 23 0:26 /ctr /sys/fs/cgroup rw - cgroup2 cgroup2 rw\n");
  write("proc/cgroup", "0::/ctr/app\n");
  write("sys/fs/cgroup/app/memory.max", std::to_string(512 * kMiB) + "\n");
  const vgr::MemoryLimit m = vgr::probe_memory_limit(16 * kGiB, files_);
  EXPECT_EQ(m.bytes, 512 * kMiB) << m.source;
}

TEST_F(FakeCgroups, GarbageIsNoLimit) {
  write("proc/mountinfo", std::string(kV2Mountinfo) + "garbage line\n- - -\n");
  write("proc/cgroup", "nonsense\n0::/a\n");
  write("sys/fs/cgroup/a/memory.max", "-5\n");
  EXPECT_EQ(vgr::probe_memory_limit(8 * kGiB, files_).bytes, 8 * kGiB);
  write("sys/fs/cgroup/a/memory.max", "12abc\n");
  EXPECT_EQ(vgr::probe_memory_limit(8 * kGiB, files_).bytes, 8 * kGiB);
  write("sys/fs/cgroup/a/memory.max", "99999999999999999999999\n");
  EXPECT_EQ(vgr::probe_memory_limit(8 * kGiB, files_).bytes, 8 * kGiB);
}

TEST(MemoryBudget, SixteenGiBGivesTheFormerDefaults) {
  const vgr::DefaultBudgets d = vgr::default_budgets({16 * kGiB, "physical memory 16.0 GiB"});
  EXPECT_EQ(d.gpu.bytes, 2048 * kMiB);
  EXPECT_EQ(d.chunk_cache.bytes, 1024 * kMiB);
  EXPECT_EQ(d.ray_bvh.bytes, 1024 * kMiB);
  EXPECT_EQ(d.clearance_cache.bytes, 256 * kMiB);
  EXPECT_NE(d.gpu.source.find("1/8 of physical memory 16.0 GiB"), std::string::npos) << d.gpu.source;
  // Caps: more memory does not raise them.
  const vgr::DefaultBudgets big = vgr::default_budgets({1024 * kGiB, "physical memory 1 TiB"});
  EXPECT_EQ(big.chunk_cache.bytes, 1024 * kMiB);
  EXPECT_NE(big.chunk_cache.source.find("cap"), std::string::npos) << big.chunk_cache.source;
}

TEST(MemoryBudget, ScalesDownAndGpuFollowsTheDriver) {
  const vgr::DefaultBudgets d = vgr::default_budgets({4 * kGiB, "cgroup"});
  EXPECT_EQ(d.gpu.bytes, 512 * kMiB);
  EXPECT_EQ(d.chunk_cache.bytes, 256 * kMiB);
  EXPECT_EQ(d.ray_bvh.bytes, 256 * kMiB);
  EXPECT_EQ(d.clearance_cache.bytes, 64 * kMiB);
  const vgr::DefaultBudgets g = vgr::default_budgets({4 * kGiB, "cgroup"}, vgr::GpuMemoryInfo{2 * kGiB, "NVX"});
  EXPECT_EQ(g.gpu.bytes, 1024 * kMiB);  // half the card, not a share of the host
  EXPECT_NE(g.gpu.source.find("NVX"), std::string::npos);
  const vgr::DefaultBudgets h = vgr::default_budgets({4 * kGiB, "cgroup"}, vgr::GpuMemoryInfo{80 * kGiB, "NVX"});
  EXPECT_EQ(h.gpu.bytes, 2048 * kMiB);
  // Unknown memory: the capped values, said so.
  const vgr::DefaultBudgets u = vgr::default_budgets({});
  EXPECT_EQ(u.chunk_cache.bytes, 1024 * kMiB);
  EXPECT_NE(u.chunk_cache.source.find("unknown"), std::string::npos);
}

TEST(MemoryBudget, DerivedDefaultsNeverExceedTheLimit) {
  std::mt19937_64 rng(15);
  std::vector<uint64_t> limits = {1, 4096, kMiB, 7 * kMiB + 3, 64 * kMiB, 1 * kGiB, 3 * kGiB + 12345, 16 * kGiB,
                                  17 * kGiB, 1ull << 50};
  for (int i = 0; i < 1000; ++i) limits.push_back(1 + rng() % (1ull << 44));
  for (uint64_t l : limits) {
    const vgr::DefaultBudgets d = vgr::default_budgets({l, "test"});
    const uint64_t sum = d.gpu.bytes + d.chunk_cache.bytes + d.ray_bvh.bytes + d.clearance_cache.bytes;
    // At most 17/64 of the limit, whatever the rounding (and so below it).
    EXPECT_LE(sum * 64, 17 * l) << l;
    EXPECT_LT(sum, l) << l;
  }
}

TEST(MemoryBudget, ThisMachine) {
  const vgr::MemoryLimit m = vgr::probe_memory_limit();
  EXPECT_GT(m.bytes, 0u) << "sysconf(_SC_PHYS_PAGES) gave nothing";
  EXPECT_LE(m.bytes, vgr::physical_memory_bytes());
  EXPECT_FALSE(m.source.empty());
}
