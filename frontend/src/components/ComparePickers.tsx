// Compare's pickers: seed groups and runs, each searched on the server and paged by cursor
// ({items, next_cursor}), so a study of thousands of runs is still pickable.
import { useEffect, useState, type ReactNode } from "react";
import { errorMessage, fetchGroups, fetchRuns } from "../api";
import type { Page, Run, RunGroup } from "../types";
import ErrorBanner from "./ErrorBanner";
import Loading from "./Loading";

const PICK_PAGE = 50;

interface Paged<T> {
  items: T[] | null;
  error: string | null;
  more: (() => void) | null;
}

/** The first page for `q`, and a loader of the next ones. */
function usePaged<T>(q: string, load: (q: string, cursor: string | undefined, signal?: AbortSignal) => Promise<Page<T>>): Paged<T> {
  const [items, setItems] = useState<T[] | null>(null);
  const [cursor, setCursor] = useState<string | null>(null);
  const [error, setError] = useState<string | null>(null);
  useEffect(() => {
    const controller = new AbortController();
    setItems(null);
    setError(null);
    load(q, undefined, controller.signal).then(
      (page) => {
        setItems(page.items);
        setCursor(page.next_cursor);
      },
      (err: unknown) => {
        if (!controller.signal.aborted) setError(errorMessage(err));
      },
    );
    return () => controller.abort();
    // eslint-disable-next-line react-hooks/exhaustive-deps -- `load` is the caller's inline fetcher; q is what it fetches
  }, [q]);
  const more = cursor
    ? () => {
        load(q, cursor).then(
          (page) => {
            setItems((current) => [...(current ?? []), ...page.items]);
            setCursor(page.next_cursor);
          },
          (err: unknown) => setError(errorMessage(err)),
        );
      }
    : null;
  return { items, error, more };
}

interface PickerProps<T> {
  what: string;
  placeholder: string;
  testId: string;
  load: (q: string, cursor: string | undefined, signal?: AbortSignal) => Promise<Page<T>>;
  id: (item: T) => number;
  label: (item: T) => ReactNode;
  selected: number[];
  onToggle: (id: number) => void;
}

function Picker<T>({ what, placeholder, testId, load, id, label, selected, onToggle }: PickerProps<T>) {
  const [draft, setDraft] = useState("");
  const [q, setQ] = useState("");
  const paged = usePaged(q, load);
  return (
    <>
      <form
        className="pick-search"
        onSubmit={(e) => {
          e.preventDefault();
          setQ(draft.trim());
        }}
      >
        <input type="search" aria-label={`Search ${what}`} placeholder={placeholder} value={draft} onChange={(e) => setDraft(e.target.value)} />
      </form>
      <ErrorBanner message={paged.error && `Could not load ${what} — ${paged.error}`} />
      {paged.items === null && !paged.error && <Loading what={what} />}
      {paged.items?.length === 0 && <p className="small muted">No {what}{q ? " match" : " yet"}.</p>}
      <ul className="pick-list" data-testid={testId}>
        {paged.items?.map((item) => (
          <li key={id(item)}>
            <label>
              <input type="checkbox" checked={selected.includes(id(item))} onChange={() => onToggle(id(item))} />
              {label(item)}
            </label>
          </li>
        ))}
      </ul>
      {paged.more && (
        <button type="button" className="small" onClick={paged.more}>
          More {what}…
        </button>
      )}
    </>
  );
}

interface Props {
  selected: number[];
  onToggle: (id: number) => void;
}

export function GroupPicker({ selected, onToggle }: Props) {
  return (
    <Picker<RunGroup>
      what="groups" placeholder="name or tag" testId="group-picker" selected={selected} onToggle={onToggle}
      load={(q, cursor, signal) => fetchGroups({ q: q || undefined, cursor, limit: PICK_PAGE }, signal)}
      id={(g) => g.id}
      label={(g) => <>#{g.id} {g.name} <span className="small muted">({g.run_ids.length} runs{g.tags.length ? ` · ${g.tags.join(", ")}` : ""})</span></>}
    />
  );
}

export function RunPicker({ selected, onToggle }: Props) {
  return (
    <Picker<Run>
      what="runs" placeholder="name, tag:paper, beta>0.1 …" testId="run-picker" selected={selected} onToggle={onToggle}
      load={(q, cursor, signal) => fetchRuns({ q: q || undefined, cursor, limit: PICK_PAGE }, signal)}
      id={(r) => r.id}
      label={(r) => <>#{r.id} {r.name} <span className="small muted">seed {r.seed} · {r.status}</span></>}
    />
  );
}
