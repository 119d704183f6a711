/* NetHack's clock in ONI Lab (trainer/envs/clock.py builds this into a copy of NLE's
 * libnethack.so, whose calls to time() it renames to oni_nethack_time).
 *
 * NetHack reads the date for the phase of the moon, Friday the 13th and the night; with a fixed
 * epoch here, the same seed plays the same game on every day. The epoch is this library's own
 * state, shared by every NetHack copy a process loads: one clock per process. */
#include <time.h>

static time_t pinned_epoch = 0;
static int pinned = 0;

/* epoch: seconds since 1970 (UTC); pin 0: the host's clock again. */
void oni_nethack_clock_set(long long epoch, int pin) {
    pinned_epoch = (time_t)epoch;
    pinned = pin;
}

time_t oni_nethack_time(time_t *out) {
    time_t now = pinned ? pinned_epoch : time(NULL);
    if (out != NULL)
        *out = now;
    return now;
}
