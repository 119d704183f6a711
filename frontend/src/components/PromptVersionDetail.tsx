import type { PromptVersion } from "../types";

interface Props {
  version: PromptVersion;
}

export default function PromptVersionDetail({ version }: Props) {
  return (
    <article className="detail">
      <p className="muted small">
        {version.kind} v{version.version} · parser <code>{version.parser}</code> · by {version.author}
        {version.parent_id !== null ? ` · parent #${version.parent_id}` : ""} ·{" "}
        {new Date(version.created_at).toLocaleString()}
      </p>
      {version.note && <p>{version.note}</p>}
      <h3>System prompt</h3>
      <pre className="code">{version.system_prompt}</pre>
      <h3>Template</h3>
      <pre className="code" data-testid="template">
        {version.template}
      </pre>
    </article>
  );
}
