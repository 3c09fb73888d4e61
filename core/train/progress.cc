#include "efflow/train/progress.h"

#include <unistd.h>

#include <algorithm>

namespace efflow {
namespace {
std::string clock_text(double seconds) {
  const int64_t s = static_cast<int64_t>(seconds + 0.5);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                static_cast<long long>(s / 60 % 60), static_cast<long long>(s % 60));
  return buf;
}
}  // namespace

std::string significant_digits(double value, int digits) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", std::clamp(digits, 1, 17), value);
  return buf;
}

ProgressBar::ProgressBar(std::string label, int64_t total, int64_t plain_every, std::FILE* out,
                         int64_t first)
    : label_(std::move(label)),
      total_(std::max<int64_t>(total, 1)),
      plain_every_(std::max<int64_t>(plain_every, 1)),
      first_(first),
      out_(out),
      tty_(isatty(fileno(out)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

double ProgressBar::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

double ProgressBar::rate_per_s(int64_t done) const {
  const double e = elapsed_s();
  return e > 0 ? static_cast<double>(done - first_) / e : 0.0;
}

void ProgressBar::update(int64_t done, const std::string& status) {
  const auto now = std::chrono::steady_clock::now();
  const double rate = rate_per_s(done);
  const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : 0.0;
  if (tty_) {
    if (done < total_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    const int width = 24;
    const int filled = static_cast<int>(width * done / total_);
    std::fprintf(out_, "\r%s [%s%s] %lld/%lld %s  %.1f it/s  ETA %s\033[K", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                 static_cast<long long>(done), static_cast<long long>(total_), status.c_str(), rate,
                 clock_text(eta).c_str());
    std::fflush(out_);
  } else if ((done % plain_every_ == 0 || done == total_) && done != last_plain_done_) {
    last_plain_done_ = done;
    std::fprintf(out_, "%s %lld/%lld %s  %.1f it/s  ETA %s\n", label_.c_str(),
                 static_cast<long long>(done), static_cast<long long>(total_), status.c_str(), rate,
                 clock_text(eta).c_str());
    std::fflush(out_);
  }
}

void ProgressBar::finish(const std::string& status) {
  if (tty_) std::fprintf(out_, "\n");
  std::fprintf(out_, "%s done: %s in %s\n", label_.c_str(), status.c_str(),
               clock_text(elapsed_s()).c_str());
  std::fflush(out_);
}

}  // namespace efflow
