/* NetHack's clock in ONI Lab (trainer/envs/clock.py builds this into a copy of NLE's
 * libnethack.so, whose calls to time() it renames to oni_nethack_time).
 *
 * NetHack reads the date for the phase of the moon, Friday the 13th and the night; with a fixed
 * epoch here, the same seed plays the same game on every day. The epoch is this library's own
 * state, shared by every NetHack copy a process loads: one clock per process. */
#include <time.h>

static time_t epoch = 0;

/* Seconds since 1970 (UTC), set before the process's NetHack copies start. */
void oni_nethack_clock_set(long long seconds) { epoch = (time_t)seconds; }

time_t oni_nethack_time(time_t *out) {
    if (out != NULL)
        *out = epoch;
    return epoch;
}
