// A unified diff (difflib.unified_diff lines, as GET /api/prompt-versions/{id}/diff sends them)
// as rows: hunk headers, removed, added and context lines with their old/new line numbers.
import "./DiffView.css";

export type DiffRowKind = "hunk" | "remove" | "add" | "context";

export interface DiffRow {
  kind: DiffRowKind;
  text: string;
  /** Line number in the old text (remove, context), or null. */
  oldLine: number | null;
  /** Line number in the new text (add, context), or null. */
  newLine: number | null;
}

const HUNK = /^@@ -(\d+)(?:,(\d+))? \+(\d+)(?:,(\d+))? @@/;

/**
 * Parse unified-diff lines. The `---`/`+++` file headers are skipped; inside a hunk the header's
 * counts decide where it ends, so a removed line that itself starts with "--" is still a line.
 */
export function parseUnifiedDiff(lines: readonly string[]): DiffRow[] {
  const rows: DiffRow[] = [];
  let oldLeft = 0;
  let newLeft = 0;
  let oldLine = 0;
  let newLine = 0;
  for (const line of lines) {
    if (oldLeft > 0 || newLeft > 0) {
      const mark = line[0];
      const text = line.slice(1);
      if (mark === "-" && oldLeft > 0) {
        rows.push({ kind: "remove", text, oldLine: oldLine++, newLine: null });
        oldLeft--;
        continue;
      }
      if (mark === "+" && newLeft > 0) {
        rows.push({ kind: "add", text, oldLine: null, newLine: newLine++ });
        newLeft--;
        continue;
      }
      if ((mark === " " || line === "") && oldLeft > 0 && newLeft > 0) {
        rows.push({ kind: "context", text, oldLine: oldLine++, newLine: newLine++ });
        oldLeft--;
        newLeft--;
        continue;
      }
      if (mark === "\\") continue; // "\ No newline at end of file"
    }
    const hunk = HUNK.exec(line);
    if (hunk) {
      const [, oldStart, oldCount, newStart, newCount] = hunk;
      oldLeft = oldCount === undefined ? 1 : Number(oldCount);
      newLeft = newCount === undefined ? 1 : Number(newCount);
      // An empty range ("-0,0") starts before line 1; its lines are numbered from start + 1.
      oldLine = oldLeft === 0 ? Number(oldStart) + 1 : Number(oldStart);
      newLine = newLeft === 0 ? Number(newStart) + 1 : Number(newStart);
      rows.push({ kind: "hunk", text: line, oldLine: null, newLine: null });
    }
    // Anything else outside a hunk is a file header ("--- a", "+++ b").
  }
  return rows;
}

const MARKS: Record<DiffRowKind, string> = { hunk: "", remove: "-", add: "+", context: " " };

interface Props {
  lines: readonly string[];
  /** What is compared, e.g. "Template"; labels the table for screen readers. */
  title: string;
}

/** Rendered as text nodes only: prompt text may contain markup. */
export default function DiffView({ lines, title }: Props) {
  const rows = parseUnifiedDiff(lines);
  if (rows.length === 0) {
    return <p className="muted small" data-testid="diff-same">{title}: no changes.</p>;
  }
  return (
    <table className="diff" aria-label={`${title} diff`}>
      <tbody>
        {rows.map((row, i) => (
          <tr key={i} className={`diff-${row.kind}`} data-kind={row.kind}>
            {row.kind === "hunk" ? (
              <td colSpan={4} className="diff-hunk-text">
                {row.text}
              </td>
            ) : (
              <>
                <td className="diff-num">{row.oldLine ?? ""}</td>
                <td className="diff-num">{row.newLine ?? ""}</td>
                <td className="diff-mark">{MARKS[row.kind]}</td>
                <td className="diff-text">{row.text}</td>
              </>
            )}
          </tr>
        ))}
      </tbody>
    </table>
  );
}
