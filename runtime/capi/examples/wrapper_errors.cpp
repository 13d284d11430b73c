// What tagan::Controller throws when it cannot be created:
//
//   wrapper_errors RIG_DIR BUNDLE
//
// with a BUNDLE that is not there prints "status <n>: <message>" and
// exits 0; exits 1 if no tagan::Error was thrown.
#include <cstdio>

#include "tagan.hpp"

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: %s RIG_DIR BUNDLE\n", argv[0]);
        return 2;
    }
    try {
        tagan::Controller ctl(argv[1], argv[2]);
        std::printf("created a controller with %zu joints\n", ctl.dof());
        return 1;
    } catch (const tagan::Error& e) {
        std::printf("status %d: %s\n", static_cast<int>(e.status()), e.what());
        return 0;
    }
}
