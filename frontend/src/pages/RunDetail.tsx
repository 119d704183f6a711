export default function RunDetailPage({ runId }: { runId: number }) {
  return <section><h2>Run {runId}</h2></section>;
}
