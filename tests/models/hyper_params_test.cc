#include "sedmon/hyper_params.h"

#include <gtest/gtest.h>

namespace sed::models {
namespace {

TEST(ModelKind, NamesRoundTrip) {
  for (ModelKind k : {ModelKind::kLogReg, ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
    auto parsed = ParseModelKind(ModelKindName(k));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, k);
  }
  auto bad = ParseModelKind("svm");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("svm"), std::string::npos);
  EXPECT_NE(bad.status().message().find("lstm"), std::string::npos);
}

TEST(HyperParams, DefaultsAreThePapers) {
  HyperParams hp;
  EXPECT_EQ(hp.hidden1, 32);
  EXPECT_EQ(hp.hidden2, 2);
  EXPECT_EQ(hp.activation, "relu");
  EXPECT_DOUBLE_EQ(hp.dropout, 0.1);
  EXPECT_EQ(hp.max_epochs, 100);
  EXPECT_EQ(hp.early_stop_metric, "accuracy");
  EXPECT_DOUBLE_EQ(hp.lr_c, 1.0);
  EXPECT_TRUE(hp.Validate().ok());
}

TEST(HyperParams, JsonRoundTrip) {
  HyperParams hp;
  hp.hidden1 = 7;
  hp.activation = "tanh";
  hp.seed = 99;
  auto back = HyperParams::FromJson(hp.ToJson());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->ToJson(), hp.ToJson());
}

TEST(HyperParams, FromJsonNamesTheBadField) {
  auto unknown = HyperParams::FromJson({{"hiden1", 3}});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("hiden1"), std::string::npos);
  auto type = HyperParams::FromJson({{"hidden1", "many"}});
  ASSERT_FALSE(type.ok());
  EXPECT_NE(type.status().message().find("hidden1"), std::string::npos);
  auto range = HyperParams::FromJson({{"dropout", 1.5}});
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.status().message().find("dropout"), std::string::npos);
  auto act = HyperParams::FromJson({{"activation", "gelu"}});
  ASSERT_FALSE(act.ok());
  EXPECT_NE(act.status().message().find("activation"), std::string::npos);
}

}  // namespace
}  // namespace sed::models
