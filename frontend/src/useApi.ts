import { useEffect, useState } from "react";

export interface ApiState<T> {
  data: T | null;
  error: string | null;
  loading: boolean;
}

/**
 * Run `load` whenever `key` changes (null means "nothing to load").
 * Stale responses are discarded and in-flight requests aborted on change/unmount.
 */
export function useApi<T>(
  key: string | null,
  load: (signal: AbortSignal) => Promise<T>,
): ApiState<T> {
  const [state, setState] = useState<ApiState<T>>({ data: null, error: null, loading: key !== null });

  useEffect(() => {
    if (key === null) {
      setState({ data: null, error: null, loading: false });
      return;
    }
    const controller = new AbortController();
    setState({ data: null, error: null, loading: true });
    load(controller.signal).then(
      (data) => {
        if (!controller.signal.aborted) setState({ data, error: null, loading: false });
      },
      (err: unknown) => {
        if (controller.signal.aborted) return;
        const message = err instanceof Error ? err.message : String(err);
        setState({ data: null, error: message, loading: false });
      },
    );
    return () => controller.abort();
    // `load` is intentionally not a dependency: callers pass inline closures keyed by `key`.
    // eslint-disable-next-line react-hooks/exhaustive-deps -- see above
  }, [key]);

  return state;
}
