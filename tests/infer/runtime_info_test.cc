#include "sedmon/runtime_info.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "sedmon/cell_kernel.h"

namespace sed {
namespace {

TEST(RuntimeInfoTest, FindsTheBlasLibTorchUses) {
  const RuntimeInfo info = DetectRuntime();
  EXPECT_FALSE(info.torch_version.empty());
  EXPECT_GE(info.torch_intra_threads, 1);
  EXPECT_FALSE(info.blas_library.empty()) << DescribeRuntime(info);
  // tools/test.sh installs OpenBLAS and sets SED_EXPECT_BLAS=openblas: the suite fails when
  // LibTorch silently runs on the reference BLAS (8x slower training).
  if (const char* expected = std::getenv("SED_EXPECT_BLAS")) {
    EXPECT_EQ(std::string(BlasKindName(info.blas)), expected) << DescribeRuntime(info);
  }
}

TEST(RuntimeInfoTest, DescriptionNamesEverything) {
  const std::string s = DescribeRuntime(DetectRuntime());
  EXPECT_NE(s.find("LibTorch"), std::string::npos);
  EXPECT_NE(s.find("BLAS"), std::string::npos);
  EXPECT_NE(s.find("intra-op"), std::string::npos);
  EXPECT_NE(s.find("cell kernel " + std::string(kernel::Isa())), std::string::npos) << s;
}

}  // namespace
}  // namespace sed
