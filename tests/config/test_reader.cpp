#include <gtest/gtest.h>

#include "rhp/config/reader.h"

namespace {

using rhp::config::ConfigError;
using rhp::config::Reader;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigReader, ReadsValuesWithinRange) {
  const Reader r = Reader::from_string("a: 0.5\nb: 3\nc: true\nd: fast\ne: [1, 2]\n", "t.yaml");
  EXPECT_DOUBLE_EQ(r.number("a", 0.0, 0.0, 1.0), 0.5);
  EXPECT_EQ(r.integer("b", 0, 0, 5), 3);
  EXPECT_TRUE(r.boolean("c", false));
  EXPECT_EQ(r.choice("d", "slow", {"slow", "fast"}), "fast");
  EXPECT_EQ(r.numbers("e", {}, 0.0, 5.0, 2), (std::vector<double>{1.0, 2.0}));
  EXPECT_DOUBLE_EQ(r.number("missing", 0.25, 0.0, 1.0), 0.25);
}

TEST(ConfigReader, OutOfRangeNamesKeyValueRangeAndLine) {
  const Reader r = Reader::from_string("world:\n  step_s: 0.5\n", "world.yaml");
  const std::string msg =
      error_of([&] { (void)r.section("world").number("step_s", 0.01, 0.001, 0.02); });
  EXPECT_NE(msg.find("world.yaml:2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("world.step_s"), std::string::npos) << msg;
  EXPECT_NE(msg.find("0.5"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[0.001, 0.02]"), std::string::npos) << msg;
}

TEST(ConfigReader, RejectsWrongTypesUnknownKeysAndBadSyntax) {
  const Reader r = Reader::from_string("n: abc\ni: 2.5\nb: maybe\nd: medium\ntypo: 1\n", "x.yaml");
  EXPECT_NE(error_of([&] { (void)r.number("n", 0, 0, 1); }).find("not a number"),
            std::string::npos);
  EXPECT_NE(error_of([&] { (void)r.integer("i", 0, 0, 5); }).find("not an integer"),
            std::string::npos);
  EXPECT_NE(error_of([&] { (void)r.boolean("b", false); }).find("not a boolean"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              (void)r.choice("d", "slow", {"slow", "fast"});
            }).find("slow, fast"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              r.reject_unknown_keys({"n", "i", "b", "d"});
            }).find("typo"),
            std::string::npos);
  EXPECT_NE(error_of([] { (void)Reader::from_string("a: [1, 2\n", "bad.yaml"); }).find("bad.yaml:"),
            std::string::npos);
  EXPECT_NE(error_of([] { (void)Reader::load_file("/nonexistent/rhp.yaml"); }).find("cannot open"),
            std::string::npos);
  EXPECT_NE(error_of([&] { (void)r.required_number("absent", 0, 1); }).find("missing"),
            std::string::npos);
}

}  // namespace
