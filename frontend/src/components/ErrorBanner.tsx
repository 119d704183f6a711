interface Props {
  message: string | null;
}

/** Visible, accessible error message; renders nothing when there is no error. */
export default function ErrorBanner({ message }: Props) {
  if (!message) return null;
  return (
    <div className="error-banner" role="alert">
      {message}
    </div>
  );
}
