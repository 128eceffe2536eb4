#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include "test_data.h"
#include "vinsm/io/json_writer.h"

namespace vinsm {
namespace {

TEST(JsonWriter, EscapesStrings) {
  std::string out;
  AppendJsonString("a\"b\\c\n\t\x01/\xc3\xa9", &out);
  EXPECT_EQ(out, "\"a\\\"b\\\\c\\n\\t\\u0001/\xc3\xa9\"");
}

TEST(JsonWriter, CompactLayout) {
  JsonWriter json(0);
  json.BeginObject();
  json.Key("a");
  json.Int(-3);
  json.Key("b");
  json.BeginArray();
  json.Bool(true);
  json.Null();
  json.String("x");
  json.BeginObject();
  json.EndObject();
  json.EndArray();
  json.Key("c");
  json.Double(std::numeric_limits<double>::quiet_NaN());
  json.Key("d");
  json.Double(std::numeric_limits<double>::infinity());
  json.EndObject();
  EXPECT_EQ(json.str(), "{\"a\":-3,\"b\":[true,null,\"x\",{}],\"c\":null,\"d\":null}");
}

TEST(JsonWriter, IndentedLayoutKeepsCompactArraysOnOneLine) {
  JsonWriter json(2);
  json.BeginObject();
  json.Key("v");
  const double values[] = {1.0, 2.5};
  json.DoubleArray(values, 2);
  json.Key("o");
  json.BeginObject();
  json.Key("k");
  json.String("s");
  json.EndObject();
  json.EndObject();
  EXPECT_EQ(json.str(), "{\n  \"v\": [1, 2.5],\n  \"o\": {\n    \"k\": \"s\"\n  }\n}");
}

TEST(JsonWriter, DoublesRoundTripBitExactly) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-300, 300);
  JsonWriter json(0);
  std::vector<double> values;
  json.BeginArray();
  for (int i = 0; i < 1000; ++i) {
    values.push_back(std::ldexp(mantissa(rng), exponent(rng)));
    json.Double(values.back());
  }
  json.EndArray();
  std::string text = json.str();
  ASSERT_EQ(text.front(), '[');
  ASSERT_EQ(text.back(), ']');
  std::replace(text.begin(), text.end(), ',', ' ');
  std::istringstream in(text.substr(1, text.size() - 2));
  for (const double expected : values) {
    std::string token;
    ASSERT_TRUE(in >> token);
    EXPECT_EQ(std::strtod(token.c_str(), nullptr), expected) << token;
  }
}

TEST(JsonWriter, SavesToFile) {
  const std::string path = testing::MakeTempDir("json_save") + "/x.json";
  JsonWriter json;
  json.BeginArray();
  json.Int(1);
  json.EndArray();
  json.SaveToFile(path);
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "[\n  1\n]\n");
}

}  // namespace
}  // namespace vinsm
