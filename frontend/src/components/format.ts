// Display formats shared by the run pages.

export function formatNumber(n: number | null | undefined, digits = 0): string {
  if (n === null || n === undefined || !Number.isFinite(n)) return "—";
  return n.toLocaleString("en-US", { maximumFractionDigits: digits, minimumFractionDigits: digits });
}

/** 12345678 -> "12.3M", 20000 -> "20k": env steps at a glance. */
export function formatSteps(n: number): string {
  if (n >= 1e9) return `${(n / 1e9).toFixed(n >= 1e10 ? 0 : 1)}B`;
  if (n >= 1e6) return `${(n / 1e6).toFixed(n >= 1e7 ? 0 : 1)}M`;
  if (n >= 1e3) return `${(n / 1e3).toFixed(n >= 1e4 ? 0 : 1)}k`;
  return String(n);
}

/** Milliseconds of an API timestamp; one without an offset is UTC (SQLite keeps none). */
export function parseTime(iso: string): number {
  return Date.parse(/[zZ]|[+-]\d\d:?\d\d$/.test(iso) ? iso : `${iso}Z`);
}

export function formatTime(iso: string | null): string {
  if (!iso) return "—";
  const t = parseTime(iso);
  return Number.isNaN(t) ? "—" : new Date(t).toLocaleString();
}

/** Seconds as "1h 02m", "3m 05s", "42s". */
export function formatDuration(seconds: number | null): string {
  if (seconds === null || !Number.isFinite(seconds) || seconds < 0) return "—";
  const s = Math.round(seconds);
  const h = Math.floor(s / 3600);
  const m = Math.floor((s % 3600) / 60);
  const rest = s % 60;
  if (h > 0) return `${h}h ${String(m).padStart(2, "0")}m`;
  if (m > 0) return `${m}m ${String(rest).padStart(2, "0")}s`;
  return `${rest}s`;
}

/** How long a run has been (or was) running: started to finished, or to `now`. */
export function runDuration(
  run: { started_at: string | null; finished_at: string | null },
  now: number = Date.now(),
): number | null {
  if (!run.started_at) return null;
  const end = run.finished_at ? parseTime(run.finished_at) : now;
  return (end - parseTime(run.started_at)) / 1000;
}

/** 1536 -> "1.5 KiB": file sizes. */
export function formatBytes(n: number): string {
  const units = ["B", "KiB", "MiB", "GiB", "TiB"];
  let value = n;
  let unit = 0;
  while (value >= 1024 && unit < units.length - 1) {
    value /= 1024;
    unit += 1;
  }
  return unit === 0 ? `${n} B` : `${value.toFixed(value >= 10 ? 0 : 1)} ${units[unit]}`;
}
