// report.html in a real browser: Debian's chromium, headless, takes a screenshot of the page
// that `efflow report` writes, and the screenshot must be an image of the window's size that is
// not blank and shows the figures, which the page links by relative paths (a broken link leaves
// no figure colours on it). Skipped, saying so, where chromium is not installed, unless
// EFFLOW_REQUIRE_CHROMIUM is set (CI installs it with scripts/install-deps.sh and sets it).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "efflow/lab/report.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

// The browser on PATH ("chromium", Debian's name), or "" when there is none.
std::string find_chromium() {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const fs::path candidate = fs::path(dir) / "chromium";
    if (!dir.empty() && ::access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return "";
}

// A finished run: loss lines and an evaluation at NFE 1 and 3 every 100 steps.
std::string write_run(const fs::path& dir, const std::string& batch, int seed) {
  fs::create_directories(dir);
  std::ofstream(dir / "config.yaml")
      << "train: {seed: " << seed << ", steps: 400, batch_size: " << batch << "}\n";
  std::ofstream m(dir / "metrics.jsonl");
  for (int step = 100; step <= 400; step += 100) {
    m << "{\"step\":" << step << ",\"loss\":" << 1.0 / step << ",\"elapsed_s\":" << step / 10
      << "}\n"
      << "{\"step\":" << step << ",\"eval\":{\"success_nfe1\":" << step / 500.0 - 0.1 * seed
      << ",\"decision_ms_nfe1\":2.0,\"success_nfe3\":" << step / 450.0
      << ",\"decision_ms_nfe3\":6.0},\"eval_s\":1.0}\n";
  }
  return dir.string();
}

TEST(ReportBrowserTest, ReportHtmlRendersWithItsFiguresInHeadlessChromium) {
  const std::string chromium = find_chromium();
  if (chromium.empty()) {
    if (std::getenv("EFFLOW_REQUIRE_CHROMIUM")) FAIL() << "EFFLOW_REQUIRE_CHROMIUM: no chromium";
    GTEST_SKIP() << "chromium is not installed (apt-get install -y chromium, or bash "
                    "scripts/install-deps.sh): report.html is not rendered";
  }
  const fs::path dir =
      fs::temp_directory_path() / ("efflow_report_browser_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const ReportSummary s =
      write_runs_report({write_run(dir / "a0", "64", 0), write_run(dir / "a1", "64", 1),
                         write_run(dir / "b0", "32", 0)},
                        (dir / "report").string());
  ASSERT_TRUE(fs::exists(s.html));
  // The report folder moved elsewhere still renders: every link in it is relative.
  fs::rename(dir / "report", dir / "moved");
  const fs::path shot = dir / "shot.png";
  constexpr int kWidth = 1000, kHeight = 1600;
  const std::string command =
      "timeout 180 " + chromium +
      " --headless --no-sandbox --disable-gpu --hide-scrollbars --user-data-dir=" +
      (dir / "profile").string() + " --screenshot=" + shot.string() +
      " --window-size=" + std::to_string(kWidth) + "," + std::to_string(kHeight) + " file://" +
      (dir / "moved" / "report.html").string() + " >" + (dir / "chromium.log").string() + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const cv::Mat image = cv::imread(shot.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty()) << shot;
  EXPECT_EQ(image.cols, kWidth);
  EXPECT_EQ(image.rows, kHeight);
  // Not blank: text, tables and figures cover part of the white page. The figures' first
  // series colour (tab10 blue, BGR 180 119 31) is on no part of the page but the figures.
  int inked = 0, figure_blue = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      if (p[0] < 200 || p[1] < 200 || p[2] < 200) ++inked;
      if (std::abs(p[0] - 180) < 16 && std::abs(p[1] - 119) < 16 && std::abs(p[2] - 31) < 16)
        ++figure_blue;
    }
  }
  EXPECT_GT(inked, kWidth * kHeight / 100) << "a blank page: " << shot;
  EXPECT_GT(figure_blue, 200) << "no figure on the page: " << shot;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace efflow
