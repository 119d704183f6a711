import { useEffect, useState } from "react";
import { fetchGoals, fetchPromptVersions } from "../api";
import { useApi } from "../useApi";
import ErrorBanner from "./ErrorBanner";
import GoalList from "./GoalList";
import PromptVersionList from "./PromptVersionList";
import PromptVersionDetail from "./PromptVersionDetail";
import { defaultVersion } from "../versions";

export default function GoalsPage() {
  const goals = useApi("goals", fetchGoals);
  const [goalName, setGoalName] = useState<string | null>(null);
  const [versionId, setVersionId] = useState<number | null>(null);

  // Select the first goal once goals arrive.
  useEffect(() => {
    if (goalName === null && goals.data && goals.data.length > 0) {
      setGoalName(goals.data[0].name);
    }
  }, [goals.data, goalName]);

  const versions = useApi(goalName, (signal) => fetchPromptVersions(goalName ?? "", signal));

  // Default to the newest version whenever a new goal's versions arrive.
  useEffect(() => {
    setVersionId(versions.data ? (defaultVersion(versions.data)?.id ?? null) : null);
  }, [versions.data]);

  const selected = versions.data?.find((v) => v.id === versionId) ?? null;

  return (
    <section className="goals-page">
      <ErrorBanner message={goals.error && `Could not load goals — ${goals.error}`} />
      <ErrorBanner
        message={versions.error && `Could not load prompt versions for "${goalName}" — ${versions.error}`}
      />
      <div className="columns">
        <div className="column">
          <h2>Goals</h2>
          {goals.loading && <p className="muted">Loading goals…</p>}
          {goals.data && <GoalList goals={goals.data} selected={goalName} onSelect={setGoalName} />}
        </div>
        <div className="column">
          <h2>Prompt versions</h2>
          {versions.loading && <p className="muted">Loading versions…</p>}
          {versions.data && (
            <PromptVersionList versions={versions.data} selectedId={versionId} onSelect={setVersionId} />
          )}
        </div>
        <div className="column column-wide">
          <h2>Template</h2>
          {selected ? (
            <PromptVersionDetail version={selected} />
          ) : (
            <p className="muted">Select a prompt version.</p>
          )}
        </div>
      </div>
    </section>
  );
}
