#include <gtest/gtest.h>

#include <cstdlib>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "grcpose/core/allocator.h"
#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/core/rng.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

TEST(Rng, SameSeedFramePurposeGivesSameStream) {
  Rng a(5, 3, "ransac"), b(5, 3, "ransac");
  for (int i = 0; i < 100; ++i) EXPECT_EQ(a.NextU64(), b.NextU64());
}

TEST(Rng, DifferentPurposeOrFrameGivesDifferentStream) {
  Rng a(5, 3, "ransac"), b(5, 3, "retrieval"), c(5, 4, "ransac");
  const uint64_t x = a.NextU64();
  EXPECT_NE(x, b.NextU64());
  EXPECT_NE(x, c.NextU64());
}

TEST(Rng, UniformAndNormalHaveExpectedMoments) {
  Rng rng(testing::TestSeed());
  double sum = 0, sum_n = 0, sum_n2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = rng.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    const double z = rng.Normal();
    sum_n += z;
    sum_n2 += z * z;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.005);
  EXPECT_NEAR(sum_n / n, 0.0, 0.01);
  EXPECT_NEAR(sum_n2 / n, 1.0, 0.02);
}

TEST(Rng, UniformIntStaysInRangeAndCoversIt) {
  Rng rng(testing::TestSeed());
  std::vector<int> counts(7, 0);
  for (int i = 0; i < 7000; ++i) ++counts[rng.UniformInt(7)];
  for (int c : counts) EXPECT_GT(c, 800);
}

TEST(InputError, MessageNamesPathAndReason) {
  const InputError e("/data/x.png", "truncated PNG");
  EXPECT_EQ(std::string(e.what()), "/data/x.png: truncated PNG");
  EXPECT_EQ(e.reason(), "truncated PNG");
}

TEST(WriteFileAtomically, WritesContentAndLeavesNoTemporary) {
  const auto dir = testing::TempDir();
  WriteFileAtomically(dir / "a.txt", "hello");
  std::ifstream in(dir / "a.txt");
  std::stringstream s;
  s << in.rdbuf();
  EXPECT_EQ(s.str(), "hello");
  int files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
}

TEST(WriteFileAtomically, FailingWriterKeepsOldFileIntact) {
  const auto dir = testing::TempDir();
  WriteFileAtomically(dir / "a.txt", "old");
  EXPECT_THROW(WriteFileAtomically(dir / "a.txt",
                                   [](std::ostream& out) {
                                     out << "partial";
                                     throw std::runtime_error("crash");
                                   }),
               std::runtime_error);
  std::ifstream in(dir / "a.txt");
  std::stringstream s;
  s << in.rdbuf();
  EXPECT_EQ(s.str(), "old");
  int files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
}

TEST(WriteFileAtomically, MissingDirectoryIsInputError) {
  EXPECT_THROW(WriteFileAtomically("/nonexistent-dir-grcpose/a.txt", "x"), InputError);
}

TEST(ParallelFor, RunsEveryIndexOnceForAnyThreadCount) {
  for (const int threads : {1, 2, 3, 8}) {
    std::vector<int> hits(37, 0);
    ParallelFor(37, threads, [&](int i) { hits[i] += 1; });
    for (int i = 0; i < 37; ++i) EXPECT_EQ(hits[i], 1) << "index " << i << ", threads " << threads;
  }
  int calls = 0;
  ParallelFor(0, 4, [&](int) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ParallelFor, RethrowsTheFirstErrorAfterAllWorkersStop) {
  for (const int threads : {1, 2, 4}) {
    EXPECT_THROW(ParallelFor(100, threads,
                             [](int i) {
                               if (i == 5) throw std::runtime_error("five");
                             }),
                 std::runtime_error);
  }
}

}  // namespace
}  // namespace grcpose

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
TEST(KeepFreedMemoryInProcess, LargeBlocksComeFromTheHeapNotFromMmap) {
  ASSERT_TRUE(grcpose::KeepFreedMemoryInProcess());
  // A 4 MiB block (a 640x480 float image is 1.2 MiB) is served from the heap, so freeing it
  // keeps its pages for the next frame; glibc's default would mmap it.
  const size_t mapped_before = mallinfo2().hblks;
  void* block = std::malloc(4 << 20);
  ASSERT_NE(block, nullptr);
  EXPECT_EQ(mallinfo2().hblks, mapped_before);
  std::free(block);
}
#endif
