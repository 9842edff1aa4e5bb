// Parameter files: docs/formats.md.
#include "formats/params.hpp"

#include <gtest/gtest.h>

#include "allow_unknown_keys.hpp"
#include "core/error.hpp"

namespace boram {
namespace params_test {

const char* kRobot = R"(format = "boram-params/1"
[body]
mass_kg = 0.462
inertia_kgm2 = 0.002
cg_distance_m = 0.06
[wheel]
mass_kg = 0.0295
radius_m = 0.041
[motor]
torque_constant_Nm_per_A = 0.4199
resistance_ohm = 119.1
inertia_kgm2 = 0.00053
friction_torque_Nm = 0.0019
[drive]
supply_V = 9.0
pwm_hz = 31370
[environment]
gravity_m_s2 = 9.81
)";

std::string message_of(const std::string& text) {
  try {
    ParamSet::parse(text, "robot.toml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string with(const std::string& from, const std::string& to) {
  std::string t = kRobot;
  auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return t.replace(at, from.size(), to);
}

TEST(Params, ReadsTheContractExample) {
  RobotParams p = robot_params(ParamSet::parse(kRobot, "robot.toml"));
  EXPECT_DOUBLE_EQ(p.body_mass_kg, 0.462);
  EXPECT_DOUBLE_EQ(p.resistance_ohm, 119.1);
  EXPECT_DOUBLE_EQ(p.pwm_hz, 31370);  // an integer in TOML
  EXPECT_DOUBLE_EQ(p.gravity_m_s2, 9.81);
}

TEST(Params, ErrorsNameFileLineKeyValueAndWhy) {
  EXPECT_EQ(message_of(with("mass_kg = 0.462", "mass_kg = -0.462")),
            "robot.toml:3: key 'body.mass_kg' = -0.462: must be positive (a mass)");
  EXPECT_EQ(message_of(with("resistance_ohm = 119.1", "resistance_ohm = 0")),
            "robot.toml:11: key 'motor.resistance_ohm' = 0: must be positive (a resistance)");
  EXPECT_EQ(message_of(with("friction_torque_Nm = 0.0019", "friction_torque_Nm = -1e-3")),
            "robot.toml:13: key 'motor.friction_torque_Nm' = -0.001: must not be negative (a "
            "friction torque)");
  EXPECT_EQ(message_of(with("supply_V = 9.0", "supply_V = \"nine\"")),
            "robot.toml:15: key 'drive.supply_V' = \"nine\": must be a number, not a string");
  EXPECT_EQ(message_of(with("radius_m = 0.041", "radius_m = nan")),
            "robot.toml:8: key 'wheel.radius_m' = nan: must be finite");
  EXPECT_EQ(message_of(with("gravity_m_s2 = 9.81", "gravity_m_s2 = inf")),
            "robot.toml:18: key 'environment.gravity_m_s2' = inf: must be finite");
  // A polarity is a sign: 0 would silence a motor, 0.5 halve it.
  const std::string head = "format = \"boram-params/1\"\n";
  EXPECT_EQ(message_of(head + "[sensors]\nmotor_left_polarity = 0\n"),
            "robot.toml:3: key 'sensors.motor_left_polarity' = 0: must be 1 or -1 (a motor's "
            "polarity)");
  EXPECT_EQ(message_of(head + "[simulation]\nmotor_right_polarity = 0.5\n"),
            "robot.toml:3: key 'simulation.motor_right_polarity' = 0.5: must be 1 or -1 (a "
            "motor's polarity)");
  EXPECT_EQ(message_of(with("boram-params/1", "boram-params/2")),
            "robot.toml:1: key 'format' = \"boram-params/2\": unknown format (expected "
            "\"boram-params/1\")");
  EXPECT_EQ(message_of(with("format = \"boram-params/1\"", "")),
            "robot.toml: missing required key 'format' (expected \"boram-params/1\")");
  EXPECT_NE(message_of(with("[wheel]", "[wheel")).find("robot.toml:6: not a valid TOML file"),
            std::string::npos);
}

TEST(Params, MissingRequiredKeyIsNamed) {
  ParamSet p = ParamSet::parse(with("inertia_kgm2 = 0.00053\n", ""), "robot.toml");
  try {
    robot_params(p);
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "robot.toml: missing required key 'motor.inertia_kgm2'");
  }
}

// An unknown key is refused, naming the nearest known key (issue 30, item
// 4): a typo must not leave the value it meant unset. With unknown keys
// allowed (--allow-unknown-keys) it is a warning.
TEST(Params, UnknownKeysAreRefusedNamingTheNearestUnlessAllowed) {
  const std::string typo = with("radius_m = 0.041", "radius_m = 0.041\nradius_mm = 41");
  EXPECT_EQ(message_of(typo),
            "robot.toml:9: unknown key 'wheel.radius_mm' (did you mean 'wheel.radius_m'?); a "
            "misspelt key would leave its value unset (give --allow-unknown-keys to ignore "
            "unknown keys)");
  EXPECT_EQ(message_of(with("mass_kg = 0.462", "mass_kgg = 0.462")),
            "robot.toml:3: unknown key 'body.mass_kgg' (did you mean 'body.mass_kg'?); a "
            "misspelt key would leave its value unset (give --allow-unknown-keys to ignore "
            "unknown keys)");
  // Nothing near: no guess.
  EXPECT_EQ(message_of(with("[environment]", "[environment]\ncolour = \"red\"")),
            "robot.toml:18: unknown key 'environment.colour'; a misspelt key would leave its "
            "value unset (give --allow-unknown-keys to ignore unknown keys)");
  testing::AllowUnknownKeys allowed;
  ParamSet p = ParamSet::parse(typo, "robot.toml");
  ASSERT_EQ(p.warnings().size(), 1u);
  EXPECT_EQ(p.warnings()[0], "robot.toml:9: unknown key 'wheel.radius_mm' ignored");
  EXPECT_FALSE(p.has("wheel.radius_mm"));
}

// One wheel's own values ([drive_model.left], [simulation.right]): the rule
// and range of the common key of the same name, or of [motor] for K and R;
// any other key there is unknown, and warned about.
TEST(Params, PerWheelKeysHaveTheirCommonKeysRules) {
  const std::string head = "format = \"boram-params/1\"\n";
  const std::string two_unknown = head +
                                  "[drive_model.left]\ntorque_constant_Nm_per_A = 0.9\n"
                                  "driver_drop_V = 1.2\n[simulation.right]\nresistance_ohm = "
                                  "250.0\nencoder_cpr = 64\n[drive_model.right]\nstructure = "
                                  "\"ideal\"\n";
  // Refused at the first by line.
  EXPECT_EQ(
      message_of(two_unknown).rfind("robot.toml:7: unknown key 'simulation.right.encoder_cpr'", 0),
      0u)
      << message_of(two_unknown);
  testing::AllowUnknownKeys allowed;
  ParamSet ok = ParamSet::parse(two_unknown, "id.toml");
  EXPECT_DOUBLE_EQ(ok.number("drive_model.left.torque_constant_Nm_per_A"), 0.9);
  EXPECT_DOUBLE_EQ(ok.number("simulation.right.resistance_ohm"), 250.0);
  ASSERT_EQ(ok.warnings().size(), 2u);
  // In line order.
  EXPECT_EQ(ok.warnings()[0], "id.toml:7: unknown key 'simulation.right.encoder_cpr' ignored");
  EXPECT_EQ(ok.warnings()[1], "id.toml:9: unknown key 'drive_model.right.structure' ignored");
  EXPECT_EQ(message_of(head + "[simulation.right]\nresistance_ohm = -5.0\n"),
            "robot.toml:3: key 'simulation.right.resistance_ohm' = -5: must be positive (a "
            "resistance)");
  EXPECT_NE(message_of(head + "[drive_model.left]\ntorque_constant_Nm_per_A = 500.0\n")
                .find("key 'drive_model.left.torque_constant_Nm_per_A' = 500: must be"),
            std::string::npos);
  EXPECT_EQ(message_of(head + "[drive_model.left]\ndriver_drop_V = -0.1\n"),
            "robot.toml:3: key 'drive_model.left.driver_drop_V' = -0.1: must not be negative (a "
            "voltage drop)");
}

TEST(Params, LaterFilesOverrideEarlierOnes) {
  ParamSet base = ParamSet::parse(kRobot, "robot.toml");
  base.merge(ParamSet::parse(
      "format = \"boram-params/1\"\n[motor]\ninertia_kgm2 = 0.0006\ninertia_kgm2_stddev = 1e-6\n",
      "identified.toml"));
  RobotParams p = robot_params(base);
  EXPECT_DOUBLE_EQ(p.motor_inertia_kgm2, 0.0006);
  EXPECT_DOUBLE_EQ(p.resistance_ohm, 119.1);
  EXPECT_EQ(base.where("motor.inertia_kgm2"), "identified.toml:3");
  EXPECT_EQ(base.where("motor.resistance_ohm"), "robot.toml:11");
  EXPECT_EQ(base.files(), "robot.toml, identified.toml");
}

TEST(Params, LoadNamesUnreadableFiles) {
  try {
    ParamSet::load({"/nonexistent/robot.toml"});
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/robot.toml: cannot open parameter file");
  }
}

}  // namespace params_test
}  // namespace boram
