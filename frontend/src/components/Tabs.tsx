import type { PageId } from "./route";

export interface Tab {
  id: PageId;
  label: string;
  href: string;
}

interface Props {
  tabs: Tab[];
  active: PageId;
}

/** The page links; each tab is a real link (middle-click opens it in a new tab). */
export default function Tabs({ tabs, active }: Props) {
  return (
    <nav className="tabs" role="tablist">
      {tabs.map((t) => (
        <a
          key={t.id}
          href={t.href}
          role="tab"
          aria-selected={t.id === active}
          className={t.id === active ? "tab tab-active" : "tab"}
        >
          {t.label}
        </a>
      ))}
    </nav>
  );
}
