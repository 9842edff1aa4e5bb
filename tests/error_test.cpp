// Errors with a kind (core/error.hpp): the kind a failure is thrown with
// survives the context every layer adds, the message is built once, and the
// layers that throw each kind do so: a fit that does not converge, a serial
// port that cannot be opened, a parameter file that cannot be used.
#include "core/error.hpp"

#include <gtest/gtest.h>

#include <string>

#include "cli_runner.hpp"
#include "core/drop_weight.hpp"
#include "core/drop_weight_synth.hpp"
#include "formats/params.hpp"
#include "link/serial_port.hpp"

namespace boram {
namespace error_test {

TEST(ErrorKinds, ContextIsAddedAsAChainThatKeepsTheKindAndTheCause) {
  const Error fit("the fit did not converge", ErrorKind::kFitFailed);
  const Error e = fit.within("right wheel").within("run.csv").noted(" (J from robot.toml)");
  EXPECT_STREQ(e.what(), "run.csv: right wheel: the fit did not converge (J from robot.toml)");
  EXPECT_EQ(e.kind(), ErrorKind::kFitFailed);
  EXPECT_EQ(e.cause(), "the fit did not converge");
  ASSERT_EQ(e.context().size(), 2u);
  EXPECT_EQ(e.context()[0], "run.csv");
  EXPECT_EQ(e.context()[1], "right wheel");
  EXPECT_EQ(Error("x").kind(), ErrorKind::kBadInput);
  EXPECT_STREQ(error_kind_name(ErrorKind::kDevice), "device");
}

TEST(ErrorKinds, AFitThatDoesNotConvergeIsAFailedFit) {
  DropWeightTruth truth;
  const SyntheticEncoder enc = ideal_drop_weight_encoder(truth);
  DropWeightOptions options;
  options.max_iterations = 1;
  try {
    fit_drop_weight({enc.t_s, enc.counts, truth.encoder_cpr},
                    {truth.load_mass_kg, truth.pulley_radius_m, truth.gravity_m_s2}, options);
    FAIL() << "one iteration converged";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kFitFailed) << e.what();
  }
}

TEST(ErrorKinds, APortThatCannotBeOpenedIsADeviceFault) {
  try {
    SerialPort port("/dev/boram-no-such-port", 250000);
    FAIL() << "opened a port that does not exist";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kDevice) << e.what();
    EXPECT_NE(std::string(e.what()).find("/dev/boram-no-such-port"), std::string::npos);
  }
}

TEST(ErrorKinds, AnUnusableParameterFileIsBadInput) {
  testing::TempDir dir;
  const std::string file = dir.file("robot.toml");
  testing::write_text(file, "format = \"boram-params/1\"\n[body]\nmass_kg = -1\n");
  try {
    robot_params(ParamSet::load({file}));
    FAIL() << "a negative mass was read";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kBadInput) << e.what();
  }
}

}  // namespace error_test
}  // namespace boram
