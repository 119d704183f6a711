// The admin token: entered once in the header, kept by this browser for every tab
// (localStorage) until "forget", sent as `Authorization: Bearer` on writes. A tiny store so every
// page sees changes at once, and other tabs too (the storage event).
import { useSyncExternalStore } from "react";

const KEY = "oni-admin-token";
const listeners = new Set<() => void>();

function storage(): Storage | null {
  try {
    return typeof localStorage === "undefined" ? null : localStorage;
  } catch {
    return null; // storage disabled by the browser: the token then lives for the page only
  }
}

let memory: string | null = storage()?.getItem(KEY) ?? null;

export function getAdminToken(): string | null {
  return memory;
}

export function setAdminToken(token: string | null): void {
  const value = token?.trim() || null;
  memory = value;
  const store = storage();
  if (value) store?.setItem(KEY, value);
  else store?.removeItem(KEY);
  listeners.forEach((notify) => notify());
}

function subscribe(listener: () => void): () => void {
  listeners.add(listener);
  return () => listeners.delete(listener);
}

// Another tab saved or forgot the token.
if (typeof window !== "undefined") {
  window.addEventListener("storage", (event) => {
    if (event.key !== KEY) return;
    memory = event.newValue;
    listeners.forEach((notify) => notify());
  });
}

export function useAdminToken(): string | null {
  return useSyncExternalStore(subscribe, getAdminToken, getAdminToken);
}
