// A catch controller shaped like a ros2_control controller (no ROS
// headers): on_configure loads the rig and calibration, on_activate
// readies it, update(time, period) reads the hardware interface's state,
// steps tagan and writes the commands back, as
// controller_interface::ControllerInterface::update does.
//
//   ros2_like RIG_DIR BUNDLE RECORDING
//
// replays a recording (the format examples/replay.c documents) through
// the node and compares every tick's output, bit for bit, with the one
// the Rust API gave. Exit 0 when every tick matches, 1 on a mismatch, 2
// on bad input.
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>

#include "tagan.hpp"

// What ros2_control's return types say, as far as this example needs.
enum class CallbackReturn { SUCCESS, FAILURE };
enum class ReturnType { OK, ERROR };

// A stand-in for the hardware interface: the state the hardware's read()
// fills each cycle (joint positions, the measurements that arrived since
// the last cycle) and the commands its write() sends.
struct HardwareInterface {
    std::size_t dof = 0;
    std::array<double, TAGAN_MAX_DOF> position{};
    bool has_stereo = false;
    TaganStereo stereo{};
    std::size_t n_hand = 0;
    std::array<TaganHand, TAGAN_MAX_HAND_ROWS> hand{};
    std::array<double, TAGAN_MAX_DOF> position_command{};
    std::array<double, TAGAN_MAX_DOF> velocity_command{};
};

class CatchControllerNode {
public:
    explicit CatchControllerNode(HardwareInterface& hw) : hw_(hw) {}

    // Not real-time: loads and checks the files.
    CallbackReturn on_configure(const std::string& rig_dir, const std::string& bundle) {
        try {
            ctl_.emplace(rig_dir, bundle);
        } catch (const tagan::Error& e) {
            std::fprintf(stderr, "on_configure: %s (status %d)\n", e.what(), static_cast<int>(e.status()));
            return CallbackReturn::FAILURE;
        }
        if (ctl_->dof() != hw_.dof) {
            std::fprintf(stderr, "on_configure: the rig has %zu joints, the hardware %zu\n", ctl_->dof(), hw_.dof);
            return CallbackReturn::FAILURE;
        }
        return CallbackReturn::SUCCESS;
    }

    // Not real-time: a fresh controller state for the next throw.
    CallbackReturn on_activate() {
        try {
            ctl_->reset();
        } catch (const tagan::Error& e) {
            std::fprintf(stderr, "on_activate: %s\n", e.what());
            return CallbackReturn::FAILURE;
        }
        return CallbackReturn::SUCCESS;
    }

    // Real-time: no allocation, no I/O, no throw. tagan runs on the
    // absolute time; period is not needed.
    ReturnType update(double time, double /*period*/) noexcept {
        status_ = ctl_->step(time, hw_.position.data(), hw_.dof, hw_.has_stereo ? &hw_.stereo : nullptr,
                             hw_.n_hand ? hw_.hand.data() : nullptr, hw_.n_hand, out_);
        if (status_ < 0) {
            return ReturnType::ERROR;  // the commands hold; ctl_->message() says why
        }
        for (std::size_t j = 0; j < hw_.dof; ++j) {
            hw_.position_command[j] = out_.q_cmd[j];
            hw_.velocity_command[j] = out_.qd_cmd[j];
        }
        return ReturnType::OK;
    }

    tagan::Status last_status() const noexcept { return status_; }
    const TaganStepOutput& last_output() const noexcept { return out_; }
    const tagan::Controller& controller() const { return *ctl_; }

private:
    HardwareInterface& hw_;
    std::optional<tagan::Controller> ctl_;
    tagan::Status status_ = TAGAN_STATUS_OK;
    TaganStepOutput out_{};
};

// The recording, read raw (little-endian, as the host).
class Recording {
public:
    explicit Recording(const char* path) : f_(path, std::ios::binary) {}
    template <class T>
    bool read(T* v, std::size_t n = 1) {
        return static_cast<bool>(f_.read(reinterpret_cast<char*>(v), static_cast<std::streamsize>(n * sizeof(T))));
    }

private:
    std::ifstream f_;
};

int main(int argc, char** argv) {
    if (argc != 4) {
        std::fprintf(stderr, "usage: %s RIG_DIR BUNDLE RECORDING\n", argv[0]);
        return 2;
    }
    Recording rec(argv[3]);
    char magic[4];
    std::uint32_t version = 0, dof = 0, ticks = 0;
    if (!rec.read(magic, 4) || std::memcmp(magic, "TGNR", 4) != 0 || !rec.read(&version) || version != 1 ||
        !rec.read(&dof) || !rec.read(&ticks) || dof > TAGAN_MAX_DOF) {
        std::fprintf(stderr, "%s: not a recording\n", argv[3]);
        return 2;
    }
    HardwareInterface hw;
    hw.dof = dof;
    CatchControllerNode node(hw);
    if (node.on_configure(argv[1], argv[2]) != CallbackReturn::SUCCESS ||
        node.on_activate() != CallbackReturn::SUCCESS) {
        return 2;
    }
    std::string names;
    for (const std::string& n : node.controller().hand_camera_names()) {
        names += (names.empty() ? "" : ", ") + n;
    }
    std::printf("hand cameras: %s\n", names.c_str());

    std::uint32_t mismatches = 0, rejected_steps = 0;
    double previous = 0.0;
    for (std::uint32_t k = 0; k < ticks; ++k) {
        // The hardware's read(): this tick's state and measurements.
        double t = 0.0;
        std::uint32_t has_stereo = 0, n_hand = 0;
        bool ok = rec.read(&t) && rec.read(hw.position.data(), dof) && rec.read(&has_stereo);
        if (ok && has_stereo) {
            ok = rec.read(&hw.stereo.t_img) && rec.read(hw.stereo.uv_left, 2) && rec.read(hw.stereo.uv_right, 2);
        }
        ok = ok && rec.read(&n_hand) && n_hand <= TAGAN_MAX_HAND_ROWS;
        for (std::uint32_t i = 0; ok && i < n_hand; ++i) {
            ok = rec.read(&hw.hand[i].camera) && rec.read(&hw.hand[i].t_img) && rec.read(hw.hand[i].uv, 2);
        }
        hw.has_stereo = has_stereo != 0;
        hw.n_hand = n_hand;
        // What the Rust API gave.
        std::int32_t want_status = 0;
        double want_q[TAGAN_MAX_DOF], want_qd[TAGAN_MAX_DOF];
        std::uint32_t want[3], want_rej[5];
        ok = ok && rec.read(&want_status) && rec.read(want_q, TAGAN_MAX_DOF) && rec.read(want_qd, TAGAN_MAX_DOF) &&
             rec.read(want, 3) && rec.read(want_rej, 5);
        if (!ok) {
            std::fprintf(stderr, "%s: truncated at tick %u\n", argv[3], k);
            return 2;
        }

        ReturnType r = node.update(t, t - previous);
        previous = t;

        const TaganStepOutput& out = node.last_output();
        const tagan::Status s = node.last_status();
        if (s == TAGAN_STATUS_INPUTS_REJECTED) {
            ++rejected_steps;
        }
        const std::uint32_t got_rej[5] = {out.rejected.non_finite, out.rejected.stale, out.rejected.unknown_camera,
                                          out.rejected.geometry, out.rejected.inconsistent};
        // The output, and what update wrote into the command interfaces.
        const bool same =
            r == ReturnType::OK && static_cast<std::int32_t>(s) == want_status &&
            std::memcmp(out.q_cmd, want_q, sizeof want_q) == 0 &&
            std::memcmp(out.qd_cmd, want_qd, sizeof want_qd) == 0 && out.dof == dof &&
            static_cast<std::uint32_t>(out.phase) == want[0] && out.cameras_used == want[1] &&
            static_cast<std::uint32_t>(out.corrected) == want[2] && std::memcmp(got_rej, want_rej, sizeof got_rej) == 0 &&
            std::memcmp(hw.position_command.data(), out.q_cmd, dof * sizeof(double)) == 0 &&
            std::memcmp(hw.velocity_command.data(), out.qd_cmd, dof * sizeof(double)) == 0;
        if (!same) {
            if (mismatches < 5) {
                std::fprintf(stderr, "tick %u (t %.3f): status %d vs %d, q_cmd[0] %.17g vs %.17g (%s)\n", k, t,
                             static_cast<int>(s), want_status, out.q_cmd[0], want_q[0],
                             node.controller().message());
            }
            ++mismatches;
        }
    }
    std::printf("replayed %u ticks through the C++ wrapper: %u mismatches, %u steps with inputs rejected\n", ticks,
                mismatches, rejected_steps);
    return mismatches == 0 ? 0 : 1;
}
