#pragma once
#include <atomic>
#include <stdexcept>
#include <string>
#include <thread>

namespace muslin {

/// A second thread used an object while another thread was inside it (see ExclusiveUse).
class ConcurrentUseError final : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Guards an object that is not thread-safe (its step releases the Python GIL and rewrites shared
/// buffers): the first thread to enter owns it until it leaves, the same thread may enter again
/// (advance_frame calls step), and any other thread gets ConcurrentUseError instead of a corrupted
/// heap.  Refusing rather than waiting keeps the order of steps the caller's decision.
class ExclusiveUse final {
public:
    class Scope final {
    public:
        Scope(ExclusiveUse& use, const char* what) : m_use(use) {
            const std::thread::id me = std::this_thread::get_id();
            std::thread::id nobody;
            if (m_use.m_owner.load(std::memory_order_acquire) != me &&
                !m_use.m_owner.compare_exchange_strong(nobody, me, std::memory_order_acq_rel))
                throw ConcurrentUseError(
                    std::string(what) + ": this Simulator is in use by another thread. A Simulator is not thread-safe: "
                    "call it from one thread at a time (hold a lock around its calls), or give each thread its own Simulator.");
            ++m_use.m_depth;
        }
        ~Scope() {
            if (--m_use.m_depth == 0) m_use.m_owner.store(std::thread::id(), std::memory_order_release);
        }
        Scope(const Scope&) = delete;
        Scope& operator=(const Scope&) = delete;

    private:
        ExclusiveUse& m_use;
    };

private:
    std::atomic<std::thread::id> m_owner{};
    int m_depth = 0;  ///< touched only by the owning thread
};

}  // namespace muslin
