// The episode viewer's pure parts: a terminal row split into runs of one colour, an episode's
// label in the picker, and which episode "latest", "best" and "worst" mean.
import type { EpisodeSummary } from "../types";

export interface ColorRun {
  text: string;
  color: number;
}

/** Consecutive characters of one NetHack colour (0-15) as one run: a span each, not 80. */
export function screenRuns(row: string, colors: readonly number[]): ColorRun[] {
  const runs: ColorRun[] = [];
  for (let i = 0; i < row.length; i++) {
    const color = (colors[i] ?? 7) & 15;
    const previous = runs[runs.length - 1];
    if (previous && previous.color === color) previous.text += row[i];
    else runs.push({ text: row[i] ?? "", color });
  }
  return runs;
}

export function episodeLabel(e: EpisodeSummary): string {
  const end = e.end === "death" && e.death_cause ? `died: ${e.death_cause}` : e.end;
  return `${e.id} · ${e.steps} steps · ${end} · return ${e.return_env.toFixed(1)}`;
}

export type EpisodePick = "latest" | "best" | "worst";

/** The newest episode, or the one with the highest or lowest return (the newest of a tie). */
export function pickEpisode(episodes: readonly EpisodeSummary[], how: EpisodePick): EpisodeSummary | undefined {
  if (how === "latest") return episodes[0];
  const sign = how === "best" ? 1 : -1;
  return episodes.reduce<EpisodeSummary | undefined>(
    (found, e) => (found === undefined || sign * (e.return_env - found.return_env) > 0 ? e : found),
    undefined,
  );
}
