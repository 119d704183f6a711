import { fetchHealth } from "../api";
import { useApi } from "../useApi";
import ErrorBanner from "./ErrorBanner";
import TokenField from "./TokenField";

export default function Header() {
  const health = useApi("health", fetchHealth);

  let status: string;
  let tone: "ok" | "bad" | "pending";
  if (health.loading) {
    status = "checking backend…";
    tone = "pending";
  } else if (health.data) {
    const { llm_url: url, llm } = health.data;
    const llmText = url ? `LLM ${url}${llm && llm.state !== "ok" ? ` (${llm.state})` : ""}` : "no LLM server";
    status = `backend ${health.data.status} · ${health.data.database} · v${health.data.version} · ${llmText}`;
    tone = health.data.status === "ok" && llm?.state !== "down" ? "ok" : "bad";
  } else {
    status = "backend unreachable";
    tone = "bad";
  }

  return (
    <header className="header">
      <div className="header-bar">
        <h1>ONI Lab</h1>
        <span className={`health health-${tone}`} data-testid="health">
          {status}
        </span>
        <TokenField />
      </div>
      <ErrorBanner message={health.error && `Health check failed — ${health.error}`} />
    </header>
  );
}
