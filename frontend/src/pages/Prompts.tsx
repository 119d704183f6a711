// Prompts per goal: the version list, a version's text, an editor that saves a new version
// (with "try it" on the draft), and a diff between any two versions with the labels that changed.
import { useEffect, useState } from "react";
import { errorMessage, fetchGoals, fetchPromptVersions } from "../api";
import ConfirmButton from "../components/ConfirmButton";
import ErrorBanner from "../components/ErrorBanner";
import GoalList from "../components/GoalList";
import PromptVersionDetail from "../components/PromptVersionDetail";
import PromptVersionList from "../components/PromptVersionList";
import type { PromptVersion } from "../types";
import { useApi } from "../useApi";
import { defaultVersion } from "../versions";
import PromptDiffPanel from "./PromptsDiff";
import PromptEditor from "./PromptsEditor";
import { promoteVersion } from "./promptsApi";
import "./Prompts.css";

type View = "version" | "edit" | "diff";

const VIEWS: { id: View; label: string }[] = [
  { id: "version", label: "Version" },
  { id: "edit", label: "Edit & try" },
  { id: "diff", label: "Diff & changed labels" },
];

export default function PromptsPage() {
  const goals = useApi("goals", fetchGoals);
  const [goalName, setGoalName] = useState<string | null>(null);
  const [reload, setReload] = useState(0);
  const [versionId, setVersionId] = useState<number | null>(null);
  const [view, setView] = useState<View>("version");
  const [diffPair, setDiffPair] = useState<[number | null, number | null]>([null, null]);

  useEffect(() => {
    if (goalName === null && goals.data && goals.data.length > 0) setGoalName(goals.data[0].name);
  }, [goals.data, goalName]);

  const versions = useApi(goalName && `${goalName}#${reload}`, (signal) =>
    fetchPromptVersions(goalName ?? "", signal),
  );

  // A new goal's versions: show its newest label version; after a save, the saved one (kept).
  useEffect(() => {
    if (!versions.data) return;
    setVersionId((id) => (versions.data?.some((v) => v.id === id) ? id : (defaultVersion(versions.data ?? [])?.id ?? null)));
  }, [versions.data]);

  const selected = versions.data?.find((v) => v.id === versionId) ?? null;

  const pickGoal = (name: string) => {
    setGoalName(name);
    setVersionId(null);
    setView("version");
    setDiffPair([null, null]);
  };
  const pickVersion = (id: number) => {
    setVersionId(id);
    if (view === "edit") setView("version");
  };
  const openDiff = (v: PromptVersion) => {
    setDiffPair([v.parent_id, v.id]);
    setView("diff");
  };
  const [promoteError, setPromoteError] = useState<string | null>(null);
  const makeProduction = async (v: PromptVersion) => {
    setPromoteError(null);
    try {
      await promoteVersion(v.id);
      setReload((n) => n + 1);
    } catch (err) {
      setPromoteError(`Could not make v${v.version} production — ${errorMessage(err)}`);
    }
  };
  const saved = (v: PromptVersion) => {
    setVersionId(v.id);
    setReload((n) => n + 1);
    openDiff(v);
  };

  return (
    <section className="prompts-page">
      <ErrorBanner message={goals.error && `Could not load goals — ${goals.error}`} />
      <ErrorBanner message={versions.error && `Could not load prompt versions for "${goalName}" — ${versions.error}`} />
      <div className="prompts-layout">
        <div className="column">
          <h2>Goals</h2>
          {goals.loading && <p className="muted">Loading goals…</p>}
          {goals.data && <GoalList goals={goals.data} selected={goalName} onSelect={pickGoal} />}
          <h2 className="spaced">Versions</h2>
          {versions.loading && <p className="muted">Loading versions…</p>}
          {versions.data && <PromptVersionList versions={versions.data} selectedId={versionId} onSelect={pickVersion} />}
        </div>
        <div className="column">
          <nav className="subtabs" role="tablist" aria-label="Prompt views">
            {VIEWS.map((v) => (
              <button
                key={v.id}
                type="button"
                role="tab"
                aria-selected={view === v.id}
                className={view === v.id ? "tab tab-active" : "tab"}
                disabled={v.id !== "diff" && selected === null}
                onClick={() => (v.id === "diff" && diffPair[1] === null && selected ? openDiff(selected) : setView(v.id))}
              >
                {v.label}
              </button>
            ))}
          </nav>
          {view === "version" &&
            (selected ? (
              <>
                <PromptVersionDetail version={selected} />
                {!selected.production && (
                  <p className="small muted" data-testid="not-production">
                    Launches of {selected.goal}'s {selected.kind} prompts do not use this version until it is made production.
                  </p>
                )}
                <ErrorBanner message={promoteError} />
                <div className="actions">
                  {!selected.production && (
                    <ConfirmButton
                      label="Make production…" className="primary"
                      question={`Launches that name no version will pin v${selected.version}; running ones keep theirs.`}
                      confirm={`Make v${selected.version} production`}
                      onConfirm={() => void makeProduction(selected)}
                    />
                  )}
                  <button type="button" onClick={() => setView("edit")}>
                    Edit as new version
                  </button>
                  {selected.parent_id !== null && (
                    <button type="button" className="secondary" onClick={() => openDiff(selected)}>
                      Diff against parent
                    </button>
                  )}
                </div>
              </>
            ) : (
              <p className="muted">Select a prompt version.</p>
            ))}
          {view === "edit" && selected && (
            <PromptEditor key={selected.id} base={selected} onSaved={saved} onCancel={() => setView("version")} />
          )}
          {view === "diff" && versions.data && (
            <PromptDiffPanel
              versions={versions.data}
              fromId={diffPair[0]}
              toId={diffPair[1]}
              onPick={(from, to) => setDiffPair([from, to])}
            />
          )}
        </div>
      </div>
    </section>
  );
}
