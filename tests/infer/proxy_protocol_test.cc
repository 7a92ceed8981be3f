#include "sedmon/proxy_protocol.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "sedmon/frame_codec.h"
#include "tests/infer/daemon_test_util.h"
#include "tests/status_testing.h"

namespace sed {
namespace {

namespace asio = boost::asio;
using testing::ProxyV2Header;

asio::ip::address A(const char* text) { return asio::ip::make_address(text); }

TEST(AddressRangesTest, ParsesListsAndMatchesByPrefix) {
  auto parsed = ParseAddressRanges("127.0.0.1/32, 10.0.0.0/8,fd00::/8,192.0.2.7");
  ASSERT_OK(parsed.status());
  const std::vector<AddressRange> r = *parsed;
  ASSERT_EQ(r.size(), 4u);
  EXPECT_EQ(FormatAddressRanges(r), "127.0.0.1/32,10.0.0.0/8,fd00::/8,192.0.2.7/32");
  EXPECT_TRUE(InRanges(r, A("127.0.0.1")));
  EXPECT_FALSE(InRanges(r, A("127.0.0.2")));
  EXPECT_TRUE(InRanges(r, A("10.200.3.4")));
  EXPECT_FALSE(InRanges(r, A("11.0.0.1")));
  EXPECT_TRUE(InRanges(r, A("fd12::1")));
  EXPECT_FALSE(InRanges(r, A("fe80::1")));
  EXPECT_TRUE(InRanges(r, A("192.0.2.7")));
  // A dual-stack listener sees IPv4 peers as IPv4-mapped IPv6 addresses.
  EXPECT_TRUE(InRanges(r, A("::ffff:10.1.2.3")));
  auto parsed_all = ParseAddressRanges("0.0.0.0/0");
  ASSERT_OK(parsed_all.status());
  const std::vector<AddressRange> all = *parsed_all;
  EXPECT_TRUE(InRanges(all, A("203.0.113.9")));
  EXPECT_FALSE(InRanges(all, A("::1")));
  EXPECT_FALSE(InRanges({}, A("127.0.0.1")));
}

TEST(AddressRangesTest, ErrorsNameTheEntry) {
  for (const char* bad :
       {"", "127.0.0.1,", "localhost/32", "10.0.0.0/33", "10.0.0.0/", "::1/129", "10.0.0.0/8x"}) {
    auto r = ParseAddressRanges(bad);
    EXPECT_FALSE(r.ok()) << bad;
  }
  auto r = ParseAddressRanges("127.0.0.1/32,10.0.0.0/40");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'10.0.0.0/40'"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("0 to 32"), std::string::npos) << r.status().message();
}

TEST(ProxyV2Test, PrefixIsToldFromAnyFrame) {
  const std::string h = ProxyV2Header("203.0.113.7", 5000, "127.0.0.1", 7450);
  const auto* d = reinterpret_cast<const uint8_t*>(h.data());
  EXPECT_EQ(ClassifyProxyPrefix(d, 1), ProxyPrefix::kNeedMore);
  EXPECT_EQ(ClassifyProxyPrefix(d, 11), ProxyPrefix::kNeedMore);
  EXPECT_EQ(ClassifyProxyPrefix(d, 12), ProxyPrefix::kProxy);
  EXPECT_EQ(ClassifyProxyPrefix(d, h.size()), ProxyPrefix::kProxy);
  // A frame of 13 bytes holding a Hello matches the signature's first four bytes at most: its
  // fifth byte would be the tag 0, which protobuf does not have.
  const uint8_t frame[] = {0x0D, 0x0A, 0x0D, 0x0A, 0x0B, 'p', 'e', 'p'};
  EXPECT_EQ(ClassifyProxyPrefix(frame, 4), ProxyPrefix::kNeedMore);
  EXPECT_EQ(ClassifyProxyPrefix(frame, 5), ProxyPrefix::kNotProxy);
  std::string hello;
  ASSERT_TRUE(AppendFrame(testing::HelloMessage(), &hello));
  EXPECT_EQ(ClassifyProxyPrefix(reinterpret_cast<const uint8_t*>(hello.data()), hello.size()),
            ProxyPrefix::kNotProxy);
  const uint8_t tls_client_hello[] = {0x16, 0x03, 0x01};
  EXPECT_EQ(ClassifyProxyPrefix(tls_client_hello, 3), ProxyPrefix::kNotProxy);
}

TEST(ProxyV2Test, ParsesIpv4Ipv6AndLocal) {
  std::string h = ProxyV2Header("203.0.113.7", 5000, "127.0.0.1", 7450);
  const auto* d = reinterpret_cast<const uint8_t*>(h.data());
  auto sized = ProxyV2HeaderSize(d);
  ASSERT_OK(sized.status());
  size_t size = *sized;
  EXPECT_EQ(size, h.size());
  EXPECT_EQ(size, 16u + 12u);
  ProxyHeader p;
  ASSERT_OK(ParseProxyV2(d, size, &p));
  EXPECT_TRUE(p.has_source);
  EXPECT_EQ(p.source.to_string(), "203.0.113.7");
  EXPECT_EQ(p.source_port, 5000);
  EXPECT_EQ(p.destination.to_string(), "127.0.0.1");
  EXPECT_EQ(p.destination_port, 7450);

  const std::string tlv(
      "\x03\x00\x04"
      "abcd",
      7);  // a CRC32C TLV: counted in the length, skipped
  h = ProxyV2Header("2001:db8::5", 40000, "2001:db8::1", 7450, /*command=*/1, tlv);
  d = reinterpret_cast<const uint8_t*>(h.data());
  sized = ProxyV2HeaderSize(d);
  ASSERT_OK(sized.status());
  size = *sized;
  EXPECT_EQ(size, 16u + 36u + 7u);  // TLVs are counted and skipped
  ASSERT_OK(ParseProxyV2(d, size, &p));
  EXPECT_EQ(p.source.to_string(), "2001:db8::5");
  EXPECT_EQ(p.source_port, 40000);

  // LOCAL: a balancer's own connection (a health check); no client address.
  h = ProxyV2Header("203.0.113.7", 5000, "127.0.0.1", 7450, /*command=*/0);
  d = reinterpret_cast<const uint8_t*>(h.data());
  ASSERT_OK(ParseProxyV2(d, h.size(), &p));
  EXPECT_FALSE(p.has_source);
}

TEST(ProxyV2Test, BadHeadersNameTheField) {
  std::string h = ProxyV2Header("203.0.113.7", 5000, "127.0.0.1", 7450);
  std::string v1 = h;
  v1[12] = 0x11;  // version 1
  auto s = ProxyV2HeaderSize(reinterpret_cast<const uint8_t*>(v1.data()));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("version 1 (expected 2)"), std::string::npos);
  std::string cmd = h;
  cmd[12] = 0x25;
  EXPECT_FALSE(ProxyV2HeaderSize(reinterpret_cast<const uint8_t*>(cmd.data())).ok());
  std::string big = h;
  big[14] = 0x10;  // 4096 bytes of addresses
  s = ProxyV2HeaderSize(reinterpret_cast<const uint8_t*>(big.data()));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("more than the 1024 taken"), std::string::npos);
  std::string udp = h;
  udp[13] = 0x12;  // IPv4 over DGRAM
  ProxyHeader p;
  Status st = ParseProxyV2(reinterpret_cast<const uint8_t*>(udp.data()), udp.size(), &p);
  EXPECT_NE(st.message().find("transport 2"), std::string::npos) << st.message();
  std::string shorter = h;
  shorter[15] = 8;  // 8 bytes of addresses for IPv4
  shorter.resize(16 + 8);
  st = ParseProxyV2(reinterpret_cast<const uint8_t*>(shorter.data()), shorter.size(), &p);
  EXPECT_NE(st.message().find("fewer than the 12 of IPv4"), std::string::npos) << st.message();
}

}  // namespace
}  // namespace sed
