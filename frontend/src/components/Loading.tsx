/** The loading state of a page or a panel: visible text, announced to screen readers. */
export default function Loading({ what }: { what: string }) {
  return (
    <p className="muted loading" role="status">
      Loading {what}…
    </p>
  );
}
