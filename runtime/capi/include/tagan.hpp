// C++17 header-only wrapper over tagan.h: a RAII handle to the catch
// controller, errors at creation as exceptions, the step as it is in C.
//
// Real-time safe (no allocation, no I/O, no throw): step, dof, message,
// native_handle, the move operations. Not real-time (they allocate, and
// throw tagan::Error on failure): the constructors, from_strings, reset,
// hand_camera_names; call them in a configure or activate transition,
// never in the control loop.
//
// A Controller is not thread-safe: use it from one thread at a time (two
// Controllers in two threads are independent). A moved-from Controller
// holds no handle: step returns TAGAN_STATUS_NULL_POINTER, dof 0.
#ifndef TAGAN_HPP
#define TAGAN_HPP

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "tagan.h"

namespace tagan {

using Status = TaganStatus;

// A failed create or reset: the status and the library's message (which
// names the file and field).
class Error : public std::runtime_error {
public:
    Error(Status status, const std::string& message) : std::runtime_error(message), status_(status) {}
    Status status() const noexcept { return status_; }

private:
    Status status_;
};

class Controller {
public:
    // From a rig folder (or a built-in rig's name), a bundle file and
    // optionally a controller.yaml (none: the defaults).
    Controller(const std::string& rig_dir, const std::string& bundle_file,
               const std::optional<std::string>& controller_file = std::nullopt) {
        check_abi();
        created(tagan_create(rig_dir.c_str(), bundle_file.c_str(),
                             controller_file ? controller_file->c_str() : nullptr, &h_));
    }

    // From the files' texts (errors name them <memory>/rig.yaml, ...).
    static Controller from_strings(const std::string& rig_yaml, const std::string& urdf,
                                   const std::string& bundle_yaml,
                                   const std::optional<std::string>& controller_yaml = std::nullopt) {
        check_abi();
        TaganController* h = nullptr;
        Status s = tagan_create_from_strings(rig_yaml.c_str(), urdf.c_str(), bundle_yaml.c_str(),
                                             controller_yaml ? controller_yaml->c_str() : nullptr, &h);
        Controller c(h);
        c.created(s);
        return c;
    }

    ~Controller() { tagan_free(h_); }
    Controller(const Controller&) = delete;
    Controller& operator=(const Controller&) = delete;
    Controller(Controller&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
    Controller& operator=(Controller&& o) noexcept {
        if (this != &o) {
            tagan_free(h_);
            h_ = std::exchange(o.h_, nullptr);
        }
        return *this;
    }

    // One control step (real-time safe). OK or INPUTS_REJECTED: `out` is
    // valid; negative: `out` is untouched and message() says why.
    Status step(const TaganStepInput& in, TaganStepOutput& out) noexcept { return tagan_step(h_, &in, &out); }

    // The same from the inputs' parts (stereo NULL: no new frame; hand
    // NULL when n_hand is 0).
    Status step(double t, const double* q, std::size_t n_q, const TaganStereo* stereo, const TaganHand* hand,
                std::size_t n_hand, TaganStepOutput& out) noexcept {
        const TaganStepInput in{t, q, n_q, stereo, hand, n_hand};
        return step(in, out);
    }

    // Number of arm joints (real-time safe).
    std::size_t dof() const noexcept { return tagan_dof(h_); }

    // Why the last step or reset did not return OK (empty if it did);
    // valid until the next call on this Controller (real-time safe).
    const char* message() const noexcept { return tagan_message(h_); }

    // The hand cameras' names, by index (TaganHand::camera). Allocates.
    std::vector<std::string> hand_camera_names() const {
        std::vector<std::string> names;
        for (std::uint32_t i = 0, n = tagan_hand_camera_count(h_); i < n; ++i) {
            const char* name = tagan_hand_camera_name(h_, i);
            names.emplace_back(name ? name : "");
        }
        return names;
    }

    // Back to the state at creation, for the next throw. Allocates.
    void reset() {
        Status s = tagan_reset(h_);
        if (s != TAGAN_STATUS_OK) {
            throw Error(s, std::string("tagan_reset: ") + tagan_message(h_));
        }
    }

    // The C handle, for calls this wrapper does not cover.
    TaganController* native_handle() const noexcept { return h_; }

private:
    explicit Controller(TaganController* h) noexcept : h_(h) {}

    static void check_abi() {
        if (tagan_abi_version() != TAGAN_ABI_VERSION) {
            throw Error(TAGAN_STATUS_INVALID_ARGUMENT, "tagan.h and the linked library disagree on the ABI version");
        }
    }

    void created(Status s) {
        if (s != TAGAN_STATUS_OK) {
            throw Error(s, tagan_last_error());
        }
    }

    TaganController* h_ = nullptr;
};

}  // namespace tagan

#endif  // TAGAN_HPP
