#pragma once
#include <chrono>

namespace muslin {

/// Adds the wall time of its scope to `seconds` (per-phase timers, paper sec. 6.2).
class ScopedTimer final {
public:
    explicit ScopedTimer(double& seconds) : m_seconds(seconds), m_start(std::chrono::steady_clock::now()) {}
    ~ScopedTimer() {
        m_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - m_start).count();
    }
    ScopedTimer(const ScopedTimer&) = delete;
    ScopedTimer& operator=(const ScopedTimer&) = delete;

private:
    double& m_seconds;
    std::chrono::steady_clock::time_point m_start;
};

}  // namespace muslin
