#include "sedmon/tls_context.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace sed {
namespace {

TEST(TlsContextTest, BadFilesAreNamed) {
  const std::string pki = std::string(SED_BINARY_DIR) + "/test_tmp/tls_context_pki";
  std::filesystem::remove_all(pki);
  ASSERT_EQ(std::system((std::string(SED_TEST_DATA_DIR) + "/tls/make_test_pki.sh " + pki).c_str()),
            0);
  auto status = [](TlsServerFiles f) {
    return MakeServerTlsContext(f, nullptr).status().message();
  };
  EXPECT_NE(status({pki + "/server.pem", "", ""}).find("go together"), std::string::npos);
  EXPECT_NE(status({pki + "/nope.pem", pki + "/server.key", ""})
                .find("--tls-cert " + pki + "/nope.pem: No such file"),
            std::string::npos);
  EXPECT_NE(status({pki + "/server.pem", pki + "/client.key", ""}).find("does not match"),
            std::string::npos);
  EXPECT_NE(status({pki + "/server.key", pki + "/server.key", ""}).find("--tls-cert"),
            std::string::npos);
  EXPECT_NE(status({pki + "/server.pem", pki + "/server.key", pki + "/server.key"})
                .find("--tls-client-ca"),
            std::string::npos);
  std::string warning;
  ::chmod((pki + "/server.key").c_str(), 0644);
  EXPECT_TRUE(MakeServerTlsContext({pki + "/server.pem", pki + "/server.key", ""}, &warning).ok());
  EXPECT_NE(warning.find("chmod o-r"), std::string::npos) << warning;
}

}  // namespace
}  // namespace sed
